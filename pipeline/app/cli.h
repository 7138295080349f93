// The scan2mesh command line: parses arguments, loads the project, calls the engine, renders
// progress and turns typed errors into one-line messages and exit codes.
#pragma once

namespace s2m {

// Exit codes: 0 success, 1 a stage or file failed, 2 invalid project or usage, 128 + the signal
// when stopped by SIGINT (130), SIGTERM (143) or SIGHUP (129).
inline constexpr int kExitOk = 0;
inline constexpr int kExitFailure = 1;
inline constexpr int kExitInvalid = 2;

int run_cli(int argc, char** argv);

}  // namespace s2m
