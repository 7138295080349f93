// Vertex colours of the finished surface from the merged scan points. Each scan's colour gain
// (exposure, white balance) is first estimated from where the scans overlap and divided out, then
// the points of every scan near a vertex blend into its colour, so two scans taken under
// different exposure neither leave a seam nor tint the parts only one of them saw. Scans with
// intensity but no colour give grey levels.
#pragma once

#include <Eigen/Core>
#include <cstddef>
#include <vector>

#include "pipeline/core/kdtree.h"
#include "pipeline/core/mesh.h"
#include "stages/surface/merge.h"

namespace s2m::surface {

struct ColorReport {
  bool colored = false;         // false: the merged points carry neither colour nor intensity
  bool from_intensity = false;  // grey levels from intensity (no colour in the scans)
  float intensity_low = 0, intensity_high = 0;  // intensities mapped to 0 and 255
  size_t unsupported = 0;       // vertices with no point within the radius: the nearest point's colour
  // Colour balance (rgb only): per scan (project order), the R, G, B gains divided out; empty
  // when it did not run. Their geometric mean over each group of overlapping scans is 1.
  std::vector<Eigen::Vector3f> gains;
  size_t balanced_pairs = 0;  // scan pairs whose overlap gave a gain ratio
};

// Per-scan colour gains from the overlaps: for points of one scan, the nearest point of each
// other scan within `radius` gives a log ratio per channel (channels below 10 or above 245, dark
// or clipped, are skipped); a pair with at least kMinBalanceSamples of them contributes its
// median, weighted by their number, to a least-squares fit of the log gains (per channel, zero
// mean over each connected group of scans). At most kBalanceQueries points are queried, evenly
// spread over the cloud. Scans that overlap no other keep gain 1. Deterministic.
constexpr size_t kMinBalanceSamples = 30;
constexpr size_t kBalanceQueries = 200000;
std::vector<Eigen::Vector3f> estimate_scan_gains(const MergedCloud& merged, const KdTree& tree, double radius,
                                                 int threads, size_t* pairs_used = nullptr);

// Each vertex gets the Gaussian-weighted mean (sigma = radius / 2) of the colours of its
// kColorNeighbors nearest merged points within `radius` (> 0), of whatever scans, after dividing
// each point's colour by its scan's gain when `balance` (estimate_scan_gains); without a point
// there, the nearest point's colour. Intensity, when there is no colour, maps linearly from the
// merged points' 1st-99th percentile range to grey 0-255. Fills mesh.colors; deterministic for
// any thread count.
constexpr int kColorNeighbors = 16;
// `tree`, when given, is a KD-tree over merged.points (the caller's, shared with other steps).
ColorReport color_vertices(TriangleMesh& mesh, const MergedCloud& merged, double radius, int threads = 1,
                           const KdTree* tree = nullptr, bool balance = true);

}  // namespace s2m::surface
