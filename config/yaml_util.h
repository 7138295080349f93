// Typed reads from yaml-cpp nodes that report problems as FILE:LINE:COL issues instead of
// throwing on the first one, and the "did you mean" helper for unknown keys.
#pragma once

#include <yaml-cpp/yaml.h>

#include <functional>
#include <string>
#include <vector>

#include "pipeline/core/errors.h"

namespace s2m {

// Collects issues for one file.
class IssueList {
 public:
  explicit IssueList(std::string file) : file_(std::move(file)) {}
  void add(const YAML::Node& at, const std::string& message);  // located at the node's mark
  void add(int line, int column, const std::string& message);
  void add_unlocated(const std::string& message);
  const std::string& file() const { return file_; }
  const std::vector<ConfigIssue>& issues() const { return issues_; }
  bool empty() const { return issues_.empty(); }
  // Throws ConfigError when any issue was recorded.
  void throw_if_any() const;

 private:
  std::string file_;
  std::vector<ConfigIssue> issues_;
};

// Parses a YAML scalar strictly (whole string). Return false on failure.
bool parse_int(const std::string& text, long long* out);
bool parse_double(const std::string& text, double* out);
bool parse_bool(const std::string& text, bool* out);  // true/false/yes/no/on/off

// The candidate closest to `name` by edit distance, or "" when none is close enough to suggest.
std::string nearest_name(const std::string& name, const std::vector<std::string>& candidates);

// " (did you mean 'x'?)" or "".
std::string did_you_mean(const std::string& name, const std::vector<std::string>& candidates);

// Runs a stage's cross-field option check (which throws StageError "stage: option: why") and
// records its error as an issue located at that option in `section`, else at the section.
void add_check_issue(const YAML::Node& section, const std::string& path, const std::function<void()>& check,
                     IssueList* issues);

// Text of a number for docs/digests: shortest form that reads back to the same double.
std::string format_number(double value);

}  // namespace s2m
