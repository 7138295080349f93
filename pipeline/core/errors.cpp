#include "pipeline/core/errors.h"

namespace s2m {

namespace {
std::string io_message(const std::string& file, const std::string& reason, long line) {
  if (line > 0) return file + ":" + std::to_string(line) + ": " + reason;
  return file + ": " + reason;
}

std::string config_message(const std::vector<ConfigIssue>& issues) {
  if (issues.empty()) return "invalid project";
  std::string m = issues.front().format();
  if (issues.size() > 1) m += " (and " + std::to_string(issues.size() - 1) + " more)";
  return m;
}
}  // namespace

IoError::IoError(std::string file, std::string reason, long line)
    : Error(io_message(file, reason, line)), file_(std::move(file)), reason_(std::move(reason)), line_(line) {}

std::string ConfigIssue::format() const {
  std::string m = file;
  if (line > 0) {
    m += ":" + std::to_string(line);
    if (column > 0) m += ":" + std::to_string(column);
  }
  return m + ": " + message;
}

ConfigError::ConfigError(std::vector<ConfigIssue> issues)
    : Error(config_message(issues)), issues_(std::move(issues)) {}

StageError::StageError(std::string stage, const std::string& message)
    : Error(stage + ": " + message), stage_(std::move(stage)) {}

}  // namespace s2m
