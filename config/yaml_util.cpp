// Typed, located reads of YAML scalars and the "did you mean" suggestion for unknown keys.
#include "config/yaml_util.h"

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>

namespace s2m {

void IssueList::add(const YAML::Node& at, const std::string& message) {
  // An invalid node (a lookup through a missing key) has no mark and would throw on Mark().
  if (!at.IsDefined()) {
    add_unlocated(message);
    return;
  }
  const YAML::Mark mark = at.Mark();
  if (mark.is_null()) {
    add_unlocated(message);
  } else {
    add(mark.line + 1, mark.column + 1, message);
  }
}

void IssueList::add(int line, int column, const std::string& message) {
  issues_.push_back(ConfigIssue{file_, line, column, message});
}

void IssueList::add_unlocated(const std::string& message) { issues_.push_back(ConfigIssue{file_, 0, 0, message}); }

void IssueList::throw_if_any() const {
  if (!issues_.empty()) throw ConfigError(issues_);
}

void add_check_issue(const YAML::Node& section, const std::string& path, const std::function<void()>& check,
                     IssueList* issues) {
  try {
    check();
  } catch (const StageError& e) {
    std::string message = e.what();
    const std::string stage_prefix = e.stage() + ": ";
    if (message.rfind(stage_prefix, 0) == 0) message.erase(0, stage_prefix.size());
    const std::string option = message.substr(0, message.find(':'));
    YAML::Node at;
    if (section.IsMap() && option.find(' ') == std::string::npos) at = section[option];
    if (at.IsDefined() && !at.IsNull()) {
      issues->add(at, path + "." + message);
    } else if (section.IsDefined() && !section.IsNull()) {
      issues->add(section, path + ": " + message);
    } else {
      issues->add_unlocated(path + ": " + message);
    }
  }
}

bool parse_int(const std::string& text, long long* out) {
  if (text.empty()) return false;
  errno = 0;
  char* end = nullptr;
  const long long v = std::strtoll(text.c_str(), &end, 10);
  if (errno != 0 || end != text.c_str() + text.size()) return false;
  *out = v;
  return true;
}

bool parse_double(const std::string& text, double* out) {
  if (text.empty()) return false;
  errno = 0;
  char* end = nullptr;
  const double v = std::strtod(text.c_str(), &end);
  if (errno != 0 || end != text.c_str() + text.size() || !std::isfinite(v)) return false;
  *out = v;
  return true;
}

bool parse_bool(const std::string& text, bool* out) {
  std::string t = text;
  std::transform(t.begin(), t.end(), t.begin(), [](unsigned char c) { return std::tolower(c); });
  if (t == "true" || t == "yes" || t == "on") {
    *out = true;
    return true;
  }
  if (t == "false" || t == "no" || t == "off") {
    *out = false;
    return true;
  }
  return false;
}

namespace {
size_t edit_distance(const std::string& a, const std::string& b) {
  std::vector<size_t> prev(b.size() + 1), cur(b.size() + 1);
  for (size_t j = 0; j <= b.size(); ++j) prev[j] = j;
  for (size_t i = 1; i <= a.size(); ++i) {
    cur[0] = i;
    for (size_t j = 1; j <= b.size(); ++j) {
      const size_t sub = prev[j - 1] + (a[i - 1] == b[j - 1] ? 0 : 1);
      cur[j] = std::min({prev[j] + 1, cur[j - 1] + 1, sub});
    }
    std::swap(prev, cur);
  }
  return prev[b.size()];
}
}  // namespace

std::string nearest_name(const std::string& name, const std::vector<std::string>& candidates) {
  std::string best;
  size_t best_d = static_cast<size_t>(-1);
  for (const auto& c : candidates) {
    const size_t d = edit_distance(name, c);
    if (d < best_d) {
      best_d = d;
      best = c;
    }
  }
  // Suggest only what is plausibly a typo: at most a third of the name changed.
  if (best.empty() || best_d > std::max<size_t>(2, name.size() / 3)) return "";
  return best;
}

std::string did_you_mean(const std::string& name, const std::vector<std::string>& candidates) {
  const std::string n = nearest_name(name, candidates);
  return n.empty() ? "" : " (did you mean '" + n + "'?)";
}

std::string format_number(double value) {
  char buf[64];
  for (int precision = 6; precision <= 17; ++precision) {
    std::snprintf(buf, sizeof buf, "%.*g", precision, value);
    if (std::strtod(buf, nullptr) == value) break;
  }
  return buf;
}

}  // namespace s2m
