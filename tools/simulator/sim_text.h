// Small shared pieces of the sequence simulators (LiDAR, depth camera, scenes, trajectories):
// the angle unit and the number text their error messages print.
#pragma once

#include <sstream>
#include <string>

namespace s2m::sim {

inline constexpr double kPi = 3.14159265358979323846;
inline constexpr double kDeg = kPi / 180.0;

// A parameter value as an error message prints it (shortest stream form: 0.5, 1e-06).
inline std::string number(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

}  // namespace s2m::sim
