// Printing of the option vocabulary (config/vocabulary.h).
#include "config/vocabulary.h"

#include "config/yaml_util.h"

namespace s2m {

std::string Length::text() const {
  if (automatic) return value == 1.0 ? "auto" : "auto*" + format_number(value);
  return format_number(value);
}

std::string AxisBox::text() const {
  if (!enabled) return "none";
  auto list = [](const Eigen::Vector3d& v) {
    return "[" + format_number(v.x()) + ", " + format_number(v.y()) + ", " + format_number(v.z()) + "]";
  };
  return "{min: " + list(min) + ", max: " + list(max) + "}";
}

}  // namespace s2m
