// Fast Point Feature Histograms (Rusu, Blodow, Beetz, ICRA 2009): a 33-bin rotation-invariant
// descriptor of the surface shape around an oriented point, for matching points between scans.
#pragma once

#include <Eigen/Core>
#include <array>
#include <vector>

namespace s2m::align {

inline constexpr int kFpfhBins = 11;             // bins per angle
inline constexpr int kFpfhDims = 3 * kFpfhBins;  // theta | alpha | phi
using FpfhDescriptor = std::array<float, kFpfhDims>;

// The Darboux-frame angles of an oriented point pair. The pair is ordered so that the source is
// the point whose normal makes the smaller angle with the line joining them, which makes the
// values independent of the order the two points are given in. u = source normal,
// v = d x u / |d x u|, w = u x v, with d the unit vector from source to target:
//   alpha = v . n_t, phi = u . d, theta = atan2(w . n_t, u . n_t).
struct PairFeature {
  double theta = 0;     // [-pi, pi]
  double alpha = 0;     // [-1, 1]
  double phi = 0;       // [-1, 1]
  double distance = 0;  // |p_t - p_s|
  bool valid = false;   // false for coincident points or a normal parallel to the line
};
PairFeature pair_feature(const Eigen::Vector3f& p1, const Eigen::Vector3f& n1, const Eigen::Vector3f& p2,
                         const Eigen::Vector3f& n2);

// FPFH of the points `queries` (indices into points) over the support cloud (points, unit
// normals). SPFH(p): histograms of the pair features of p with each neighbour
// within `radius`, each 11-bin angle histogram scaled to sum 100. FPFH(p) = SPFH(p) + the
// neighbours' SPFH weighted by 1 / distance, that sum again scaled to 100 per angle (the weighting
// of Rusu 2009; the rescaling keeps it independent of the length unit). A query with fewer than
// `min_neighbors` other points within radius gets an all-zero descriptor (see fpfh_valid).
// Parallel over points with `threads` (0 = all); identical for any thread count.
std::vector<FpfhDescriptor> compute_fpfh(const std::vector<Eigen::Vector3f>& points,
                                         const std::vector<Eigen::Vector3f>& normals,
                                         const std::vector<int>& queries, double radius, int threads,
                                         int min_neighbors = 5);

// False for the all-zero descriptor of a point without enough neighbours.
bool fpfh_valid(const FpfhDescriptor& descriptor);

// Euclidean distance between descriptors.
double fpfh_distance(const FpfhDescriptor& a, const FpfhDescriptor& b);

}  // namespace s2m::align
