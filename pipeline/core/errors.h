// Typed errors thrown by library code. Each carries the context a user needs (file, line, column,
// field); only the CLI turns them into one-line messages and exit codes.
#pragma once

#include <stdexcept>
#include <string>
#include <vector>

namespace s2m {

// Base of every error scan2mesh throws on purpose.
class Error : public std::runtime_error {
 public:
  explicit Error(const std::string& message) : std::runtime_error(message) {}
};

// A file could not be read or written, or its content is not what was expected.
// what() is "FILE: reason" (or "FILE:LINE: reason" when a line is known).
class IoError : public Error {
 public:
  IoError(std::string file, std::string reason, long line = 0);
  const std::string& file() const { return file_; }
  const std::string& reason() const { return reason_; }
  long line() const { return line_; }

 private:
  std::string file_;
  std::string reason_;
  long line_;
};

// One problem found in a project file, located as FILE:LINE:COL (1-based; 0 = unknown).
struct ConfigIssue {
  std::string file;
  int line = 0;
  int column = 0;
  std::string message;
  std::string format() const;  // "FILE:LINE:COL: message"
};

// A project file is invalid. Holds every problem found, not just the first.
class ConfigError : public Error {
 public:
  explicit ConfigError(std::vector<ConfigIssue> issues);
  const std::vector<ConfigIssue>& issues() const { return issues_; }

 private:
  std::vector<ConfigIssue> issues_;
};

// A stage cannot run or failed on its data (e.g. an input is missing, no scan overlaps).
class StageError : public Error {
 public:
  StageError(std::string stage, const std::string& message);
  const std::string& stage() const { return stage_; }

 private:
  std::string stage_;
};

// The command line asks for something impossible: an unknown stage, a flag that cannot be
// combined, a file name of an unknown format. what() is "FLAG: reason".
class UsageError : public Error {
 public:
  UsageError(const std::string& flag, const std::string& reason) : Error(flag + ": " + reason) {}
};

// The user asked to stop (SIGINT); thrown at a safe point.
class Cancelled : public Error {
 public:
  Cancelled() : Error("cancelled by user") {}
};

}  // namespace s2m
