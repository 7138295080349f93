// The vocabulary of options that algorithm headers use (lengths in scan units or `auto`, boxes),
// free of YAML: the declarations that decode them are config/schema.h's, included only where a
// schema is defined or used.
#pragma once

#include <Eigen/Core>
#include <string>

namespace s2m {

// A length in the scans' units, or `auto`: a multiple of the measured scan resolution (median
// nearest-neighbour spacing). In YAML: a number, `auto` (the option's default multiple) or
// `auto*K` (K times the resolution).
struct Length {
  bool automatic = true;
  double value = 1.0;  // automatic: multiple of the resolution; otherwise the length itself

  static Length Auto(double multiple) { return Length{true, multiple}; }
  static Length Absolute(double length) { return Length{false, length}; }
  double resolve(double resolution) const { return automatic ? value * resolution : value; }
  std::string text() const;  // "auto*1.5" or "0.002"
  bool operator==(const Length& o) const { return automatic == o.automatic && value == o.value; }
};

// An axis-aligned box, or none (`enabled` false). In YAML: `{min: [x, y, z], max: [x, y, z]}`,
// min <= max on every axis (bounds inclusive), or `none`.
struct AxisBox {
  bool enabled = false;
  Eigen::Vector3d min = Eigen::Vector3d::Zero();
  Eigen::Vector3d max = Eigen::Vector3d::Zero();

  bool contains(const Eigen::Vector3d& p) const {
    return (p.array() >= min.array()).all() && (p.array() <= max.array()).all();
  }
  std::string text() const;  // "none" or "{min: [x, y, z], max: [x, y, z]}"
};

// Declared in config/schema.h; stage headers name their schema accessor with this alone.
template <class T>
class Schema;

}  // namespace s2m
