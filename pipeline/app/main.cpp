// scan2mesh executable: sets up the OpenMP environment, then hands over to the CLI.
#include <unistd.h>

#include <cstdlib>

#include "pipeline/app/cli.h"

int main(int argc, char** argv) {
  // OpenMP reads OMP_WAIT_POLICY when the runtime loads, before main: spin-waiting workers run
  // 5-15x slower when another process holds a core, so re-start once with passive waiting.
  if (std::getenv("OMP_WAIT_POLICY") == nullptr) {
    setenv("OMP_WAIT_POLICY", "PASSIVE", 1);
    execv("/proc/self/exe", argv);
    // If re-exec is impossible, run with the runtime's default policy.
  }
  return s2m::run_cli(argc, argv);
}
