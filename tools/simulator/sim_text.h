// Small shared pieces of the sequence simulators (LiDAR, depth camera, scenes, trajectories):
// the number text their error messages print (angles: pipeline/core/math.h).
#pragma once

#include <sstream>
#include <string>

namespace s2m::sim {

// A parameter value as an error message prints it (shortest stream form: 0.5, 1e-06).
inline std::string number(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

}  // namespace s2m::sim
