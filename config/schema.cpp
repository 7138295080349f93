// Option declarations: Length/Range parsing and printing used by every stage Schema.
#include "config/schema.h"

namespace s2m {

namespace {
const char* const kAxes[] = {"x", "y", "z"};
}  // namespace

bool decode_axis_box(const YAML::Node& node, const std::string& path, AxisBox* out, IssueList* issues) {
  const char* expected = "expected {min: [x, y, z], max: [x, y, z]} or none, got ";
  if (node.IsScalar() && node.Scalar() == "none") {
    *out = AxisBox{};
    return true;
  }
  if (!node.IsMap()) {
    issues->add(node, path + ": " + expected + describe(node));
    return false;
  }
  AxisBox box;
  box.enabled = true;
  bool ok = true;
  bool has_min = false, has_max = false;
  for (const auto& kv : node) {
    const std::string key = kv.first.IsScalar() ? kv.first.Scalar() : "";
    Eigen::Vector3d* corner = key == "min" ? &box.min : key == "max" ? &box.max : nullptr;
    if (corner == nullptr) {
      issues->add(kv.first, "unknown key '" + key + "' in " + path + did_you_mean(key, {"min", "max"}));
      ok = false;
      continue;
    }
    bool& seen = key == "min" ? has_min : has_max;
    if (seen) {
      issues->add(kv.first, "duplicate key '" + key + "' in " + path);
      ok = false;
      continue;
    }
    seen = true;
    const YAML::Node& v = kv.second;
    const std::string what = path + "." + key + ": expected a list of 3 numbers [x, y, z], got ";
    if (!v.IsSequence() || v.size() != 3) {
      issues->add(v,
                  what + (v.IsSequence() ? "a list of " + std::to_string(v.size()) + " items" : describe(v)));
      ok = false;
      continue;
    }
    for (size_t i = 0; i < 3; ++i) {
      if (!v[i].IsScalar() || !parse_double(v[i].Scalar(), &(*corner)[i])) {
        issues->add(v[i], what + describe(v[i]) + " for " + kAxes[i]);
        ok = false;
      }
    }
  }
  for (const char* key : {"min", "max"}) {
    if (!(std::string(key) == "min" ? has_min : has_max)) {
      issues->add(node, path + ": missing '" + key + "' (" + expected + describe(node) + ")");
      ok = false;
    }
  }
  if (!ok) return false;
  for (int i = 0; i < 3; ++i) {
    if (box.min[i] > box.max[i]) {
      issues->add(node, path + ": min > max on " + kAxes[i] + " (" + format_number(box.min[i]) + " > " +
                            format_number(box.max[i]) + ")");
      ok = false;
    }
  }
  if (ok) *out = box;
  return ok;
}

bool Range::contains(double v) const {
  if (min_open ? !(v > min) : !(v >= min)) return false;
  if (max_open ? !(v < max) : !(v <= max)) return false;
  return true;
}

std::string Range::text() const {
  const bool has_min = min > -std::numeric_limits<double>::infinity();
  const bool has_max = max < std::numeric_limits<double>::infinity();
  if (has_min && has_max) {
    return std::string(min_open ? "(" : "[") + format_number(min) + ", " + format_number(max) + (max_open ? ")" : "]");
  }
  if (has_min) return std::string(min_open ? "> " : ">= ") + format_number(min);
  if (has_max) return std::string(max_open ? "< " : "<= ") + format_number(max);
  return "";
}

bool parse_length(const std::string& text, double default_multiple, Length* out, std::string* error) {
  if (text == "auto") {
    *out = Length::Auto(default_multiple);
    return true;
  }
  if (text.rfind("auto*", 0) == 0) {
    double k = 0;
    if (!parse_double(text.substr(5), &k)) {
      *error = "bad multiple after 'auto*'";
      return false;
    }
    *out = Length::Auto(k);
    return true;
  }
  double v = 0;
  if (!parse_double(text, &v)) {
    *error = "not a number";
    return false;
  }
  *out = Length::Absolute(v);
  return true;
}

std::string describe(const YAML::Node& node) {
  if (!node || node.IsNull()) return "nothing";
  if (node.IsScalar()) return "'" + node.Scalar() + "'";
  if (node.IsSequence()) return "a list";
  return "a mapping";
}

}  // namespace s2m
