// Seeded random draws of the simulators: one generator per (seed, item, stream) and our own
// uniform and normal transforms, so that every platform and thread count gets the same numbers.
#pragma once

#include <cmath>
#include <cstdint>
#include <random>

namespace s2m::sim {

// Independent random streams; a stream's draws never shift when another is used. The values are
// part of the simulators' output (changing one changes every file they write).
enum Stream : uint32_t {
  kCellStream = 0,      // turntable scanner: per-cell dropout and noise
  kJitterStream = 1,    // turntable scanner: per-view yaw jitter
  kLidarStream = 2,     // LiDAR: per-cell dropout and noise
  kDepthStream = 3,     // depth camera: per-pixel dropout and noise
  kOdometryStream = 4,  // odometry: per-increment pose noise
  kSceneStream = 5,     // scene layouts
  kPathStream = 6,      // trajectory wobble
  kGainStream = 7,      // turntable scanner: per-view colour gain
};

inline std::mt19937_64 make_generator(uint64_t seed, uint64_t item, Stream stream) {
  // seed_seq's mixing is specified by the standard, so this is the same on every platform.
  std::seed_seq seq{static_cast<uint32_t>(seed), static_cast<uint32_t>(seed >> 32),
                    static_cast<uint32_t>(item), static_cast<uint32_t>(item >> 32),
                    static_cast<uint32_t>(stream)};
  return std::mt19937_64(seq);
}

// Uniform in [0, 1) from the top 53 bits. Our own transforms (not std::*_distribution, whose
// algorithms differ between standard libraries) keep the output identical across platforms.
inline double uniform01(std::mt19937_64& g) { return static_cast<double>(g() >> 11) * 0x1.0p-53; }

// Uniform in [lo, hi).
inline double uniform(std::mt19937_64& g, double lo, double hi) { return lo + (hi - lo) * uniform01(g); }

// Standard normal by Box-Muller from two uniform draws (one output used: a fixed number of draws).
inline double standard_normal(std::mt19937_64& g) {
  constexpr double kTwoPi = 6.28318530717958647692;
  const double u1 = 1.0 - uniform01(g);  // (0, 1]: log is finite
  const double u2 = uniform01(g);
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(kTwoPi * u2);
}

}  // namespace s2m::sim
