// Mesh quality against points: accuracy (points sampled uniformly on the mesh, distance to the
// nearest reference point) and completeness (each reference point, distance to the mesh surface).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "pipeline/core/mesh.h"

namespace s2m {

struct DistanceStats {
  size_t count = 0;
  double mean = 0;
  double median = 0;  // middle value; mean of the two middle values for an even count
  double p95 = 0;     // nearest rank: the ceil(0.95 * count)-th smallest value
  double max = 0;
};

struct MeshMetricsOptions {
  size_t samples = 200000;  // points sampled uniformly by area on the mesh for accuracy
  uint64_t seed = 1;        // sampling seed (results deterministic for any thread count)
  double tolerance = 1.0;   // completeness: share of reference points within this distance
};

struct MeshMetrics {
  DistanceStats accuracy;          // mesh samples -> nearest reference point
  DistanceStats completeness;      // reference points -> nearest point on the mesh
  double completeness_within = 0;  // share of reference points within options.tolerance
  double accuracy_within = 0;      // share of mesh samples within options.tolerance of a reference point
};

// Both measures for one mesh. A mesh without area gives no accuracy samples (accuracy.count = 0)
// and infinite completeness distances; no reference points give accuracy distances of +inf.
// `threads`: OpenMP threads (0 = all); the result is identical for any value.
MeshMetrics mesh_metrics(const TriangleMesh& mesh, const std::vector<Eigen::Vector3f>& reference,
                         const MeshMetricsOptions& options, int threads = 1);

// Distance from each query point to the nearest point of the mesh surface (CGAL AABB tree).
// Faces of zero area are skipped (they add no surface); +inf for every query when no face is left.
// Throws s2m::Error when a face refers to a vertex that does not exist.
std::vector<double> distances_to_mesh(const TriangleMesh& mesh, const std::vector<Eigen::Vector3f>& queries,
                                      int threads = 1);

// `count` points uniformly distributed by area over the faces: stratified along the faces'
// cumulative area (sample k falls in the k-th of `count` equal area slices, offset at random),
// each sample drawing from its own generator seeded by (seed, k), so the result depends only on
// (mesh, count, seed). Empty when the mesh has no area.
std::vector<Eigen::Vector3d> sample_mesh_surface(const TriangleMesh& mesh, size_t count, uint64_t seed);

// Mean, median, p95 and max of a list of distances (all zero with count 0 for an empty list).
DistanceStats distance_stats(std::vector<double> values);

// Share of the values that are <= limit (0 for none).
double share_at_most(const std::vector<double>& values, double limit);

}  // namespace s2m
