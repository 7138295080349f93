// Option declarations: Length/Range parsing and printing used by every stage Schema.
#include "config/schema.h"

namespace s2m {

std::string Length::text() const {
  if (automatic) return value == 1.0 ? "auto" : "auto*" + format_number(value);
  return format_number(value);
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
