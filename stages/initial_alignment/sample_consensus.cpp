// RANSAC over correspondences. Determinism: samples are drawn sequentially from one generator,
// evaluated in parallel into per-sample slots, and merged in draw order.
#include "stages/initial_alignment/sample_consensus.h"

#include <Eigen/SVD>
#include <algorithm>
#include <cmath>
#include <random>

#include "pipeline/core/math.h"
#include "pipeline/core/parallel.h"

namespace s2m::align {

namespace {

// Uniform integer in [0, n) from one 64-bit draw (multiply-shift; the same on every platform,
// unlike std::uniform_int_distribution).
uint64_t draw_below(std::mt19937_64& rng, uint64_t n) {
  return static_cast<uint64_t>((static_cast<unsigned __int128>(rng()) * n) >> 64);
}

// Twice the triangle's area over its longest edge squared: 0 for collinear points, ~0.87 for an
// equilateral triangle.
double triangle_shape(const std::array<Eigen::Vector3d, 3>& p) {
  const double e01 = (p[1] - p[0]).squaredNorm();
  const double e12 = (p[2] - p[1]).squaredNorm();
  const double e20 = (p[0] - p[2]).squaredNorm();
  const double longest = std::max({e01, e12, e20});
  if (!(longest > 0)) return 0;
  return (p[1] - p[0]).cross(p[2] - p[0]).norm() / longest;
}

// Minimum shape of a usable sample: flatter triangles determine the rotation about their long
// edge poorly.
constexpr double kMinTriangleShape = 0.05;

struct Candidate {
  Eigen::Isometry3d transform = Eigen::Isometry3d::Identity();
  int inliers = 0;
  double sse = 0;  // sum of squared inlier distances
  long order = 0;  // draw number: the tie-break
};

bool better(const Candidate& a, const Candidate& b) {
  return a.inliers != b.inliers ? a.inliers > b.inliers : a.order < b.order;
}

struct Counted {
  int inliers = 0;
  double sse = 0;
};

Counted count_inliers(const Eigen::Isometry3d& t, const std::vector<Eigen::Vector3d>& src,
                      const std::vector<Eigen::Vector3d>& dst, double max_d2,
                      std::vector<int>* which = nullptr, std::vector<double>* d2_out = nullptr) {
  Counted c;
  const Eigen::Matrix3d r = t.linear();
  const Eigen::Vector3d tr = t.translation();
  for (size_t i = 0; i < src.size(); ++i) {
    const double d2 = (r * src[i] + tr - dst[i]).squaredNorm();
    if (d2 <= max_d2) {
      ++c.inliers;
      c.sse += d2;
      if (which) which->push_back(static_cast<int>(i));
      if (d2_out) d2_out->push_back(d2);
    }
  }
  return c;
}

}  // namespace

const char* sample_check_name(SampleCheck check) {
  switch (check) {
    case SampleCheck::kAccepted:
      return "accepted";
    case SampleCheck::kDegenerate:
      return "degenerate";
    case SampleCheck::kEdgeLength:
      return "edge_length";
    case SampleCheck::kDistance:
      return "distance";
    case SampleCheck::kNormal:
      return "normal";
  }
  return "?";
}

double rotation_difference_deg(const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
  const Eigen::Matrix3d r = a.linear().transpose() * b.linear();
  const double c = std::clamp((r.trace() - 1.0) / 2.0, -1.0, 1.0);
  return std::acos(c) * 180.0 / kPi;
}

bool edge_lengths_similar(const std::array<Eigen::Vector3d, 3>& a, const std::array<Eigen::Vector3d, 3>& b,
                          double similarity) {
  for (int i = 0; i < 3; ++i) {
    for (int j = i + 1; j < 3; ++j) {
      const double la = (a[i] - a[j]).norm();
      const double lb = (b[i] - b[j]).norm();
      if (std::min(la, lb) < similarity * std::max(la, lb)) return false;
    }
  }
  return true;
}

bool fit_rigid(const std::vector<Eigen::Vector3d>& source, const std::vector<Eigen::Vector3d>& target,
               const std::vector<double>& weights, Eigen::Isometry3d* out) {
  const size_t n = std::min(source.size(), target.size());
  if (n < 3) return false;
  double wsum = 0;
  Eigen::Vector3d cs = Eigen::Vector3d::Zero();
  Eigen::Vector3d ct = Eigen::Vector3d::Zero();
  for (size_t i = 0; i < n; ++i) {
    const double w = weights.empty() ? 1.0 : weights[i];
    if (!(w > 0)) continue;
    wsum += w;
    cs += w * source[i];
    ct += w * target[i];
  }
  if (!(wsum > 0)) return false;
  cs /= wsum;
  ct /= wsum;
  Eigen::Matrix3d h = Eigen::Matrix3d::Zero();
  for (size_t i = 0; i < n; ++i) {
    const double w = weights.empty() ? 1.0 : weights[i];
    if (!(w > 0)) continue;
    h += w * (source[i] - cs) * (target[i] - ct).transpose();
  }
  Eigen::JacobiSVD<Eigen::Matrix3d> svd(h, Eigen::ComputeFullU | Eigen::ComputeFullV);
  const Eigen::Vector3d s = svd.singularValues();
  // Rank < 2 (all points on a line or one point): the rotation about that line is free.
  if (!(s(0) > 0) || s(1) < 1e-10 * s(0)) return false;
  Eigen::Matrix3d d = Eigen::Matrix3d::Identity();
  if ((svd.matrixV() * svd.matrixU().transpose()).determinant() < 0) d(2, 2) = -1;
  const Eigen::Matrix3d r = svd.matrixV() * d * svd.matrixU().transpose();
  out->linear() = r;
  out->translation() = ct - r * cs;
  out->makeAffine();
  return true;
}

SampleCheck check_sample(const std::array<Eigen::Vector3d, 3>& source,
                         const std::array<Eigen::Vector3d, 3>& target,
                         const std::array<Eigen::Vector3d, 3>* source_normals,
                         const std::array<Eigen::Vector3d, 3>* target_normals, const RansacOptions& options,
                         Eigen::Isometry3d* transform) {
  if (triangle_shape(source) < kMinTriangleShape || triangle_shape(target) < kMinTriangleShape)
    return SampleCheck::kDegenerate;
  if (!edge_lengths_similar(source, target, options.edge_length_similarity)) return SampleCheck::kEdgeLength;
  Eigen::Isometry3d t;
  if (!fit_rigid({source.begin(), source.end()}, {target.begin(), target.end()}, {}, &t))
    return SampleCheck::kDegenerate;
  const double max_d2 = options.max_correspondence_distance * options.max_correspondence_distance;
  for (int k = 0; k < 3; ++k)
    if ((t * source[k] - target[k]).squaredNorm() > max_d2) return SampleCheck::kDistance;
  if (source_normals && target_normals && options.normal_angle_deg < 180) {
    const double min_cos = std::cos(options.normal_angle_deg * kPi / 180.0);
    for (int k = 0; k < 3; ++k)
      if ((t.linear() * (*source_normals)[k]).dot((*target_normals)[k]) < min_cos)
        return SampleCheck::kNormal;
  }
  *transform = t;
  return SampleCheck::kAccepted;
}

RansacResult ransac_registration(const std::vector<Eigen::Vector3f>& source_points,
                                 const std::vector<Eigen::Vector3f>& source_normals,
                                 const std::vector<Eigen::Vector3f>& target_points,
                                 const std::vector<Eigen::Vector3f>& target_normals,
                                 const std::vector<Correspondence>& correspondences,
                                 const RansacOptions& options, uint64_t seed, int threads) {
  RansacResult result;
  const size_t n = correspondences.size();
  if (n < 3 || !(options.max_correspondence_distance > 0)) return result;
  const int nt = omp_threads(threads);
  const bool with_normals = source_normals.size() == source_points.size() &&
                            target_normals.size() == target_points.size() && options.normal_angle_deg < 180;

  std::vector<Eigen::Vector3d> cs(n), ct(n), ns(n), ntg(n);
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  for (size_t i = 0; i < n; ++i) {
    cs[i] = source_points[correspondences[i].source].cast<double>();
    ct[i] = target_points[correspondences[i].target].cast<double>();
    centroid += cs[i] / static_cast<double>(n);
    if (with_normals) {
      ns[i] = source_normals[correspondences[i].source].cast<double>();
      ntg[i] = target_normals[correspondences[i].target].cast<double>();
    }
  }
  const double max_d2 = options.max_correspondence_distance * options.max_correspondence_distance;
  const double distinct_shift = 3.0 * options.max_correspondence_distance;
  auto same_hypothesis = [&](const Eigen::Isometry3d& a, const Eigen::Isometry3d& b) {
    return rotation_difference_deg(a, b) <= options.distinct_angle_deg &&
           (a * centroid - b * centroid).norm() <= distinct_shift;
  };

  // Best distinct candidates so far, best first; a newcomer close to a kept one replaces it only
  // when it is better.
  const size_t keep = static_cast<size_t>(std::max(1, options.max_hypotheses)) * 2;
  std::vector<Candidate> top;
  auto offer = [&](const Candidate& c) {
    for (Candidate& e : top) {
      if (same_hypothesis(e.transform, c.transform)) {
        if (better(c, e)) e = c;
        std::sort(top.begin(), top.end(), better);
        return;
      }
    }
    top.push_back(c);
    std::sort(top.begin(), top.end(), better);
    if (top.size() > keep) top.resize(keep);
  };

  std::mt19937_64 rng(seed);
  const int batch = std::max(1, options.batch_size);
  const int max_iterations = std::max(1, options.max_iterations);
  const double log_fail = std::log(1.0 - std::clamp(options.confidence, 1e-9, 1.0 - 1e-12));
  long needed = max_iterations;
  std::vector<std::array<int, 3>> samples(batch);
  std::vector<SampleCheck> checks(batch);
  std::vector<Candidate> slots(batch);
  int best_inliers = 0;

  while (result.iterations < needed) {
    const int b = static_cast<int>(std::min<long>(batch, needed - result.iterations));
    for (int k = 0; k < b; ++k) {
      const uint64_t a = draw_below(rng, n);
      uint64_t c1 = draw_below(rng, n - 1);
      if (c1 >= a) ++c1;
      uint64_t c2 = draw_below(rng, n - 2);
      const uint64_t lo = std::min(a, c1), hi = std::max(a, c1);
      if (c2 >= lo) ++c2;
      if (c2 >= hi) ++c2;
      samples[k] = {static_cast<int>(a), static_cast<int>(c1), static_cast<int>(c2)};
    }
#pragma omp parallel for schedule(dynamic, 16) num_threads(nt)
    for (int k = 0; k < b; ++k) {
      const auto& s = samples[k];
      const std::array<Eigen::Vector3d, 3> src{cs[s[0]], cs[s[1]], cs[s[2]]};
      const std::array<Eigen::Vector3d, 3> dst{ct[s[0]], ct[s[1]], ct[s[2]]};
      std::array<Eigen::Vector3d, 3> srcn, dstn;
      if (with_normals) {
        srcn = {ns[s[0]], ns[s[1]], ns[s[2]]};
        dstn = {ntg[s[0]], ntg[s[1]], ntg[s[2]]};
      }
      Candidate& slot = slots[k];
      checks[k] = check_sample(src, dst, with_normals ? &srcn : nullptr, with_normals ? &dstn : nullptr,
                               options, &slot.transform);
      if (checks[k] != SampleCheck::kAccepted) continue;
      const Counted c = count_inliers(slot.transform, cs, ct, max_d2);
      slot.inliers = c.inliers;
      slot.sse = c.sse;
      slot.order = result.iterations + k;
    }
    for (int k = 0; k < b; ++k) {
      switch (checks[k]) {
        case SampleCheck::kDegenerate:
          ++result.rejected_degenerate;
          break;
        case SampleCheck::kEdgeLength:
          ++result.rejected_edge_length;
          break;
        case SampleCheck::kDistance:
          ++result.rejected_distance;
          break;
        case SampleCheck::kNormal:
          ++result.rejected_normal;
          break;
        case SampleCheck::kAccepted:
          ++result.evaluated;
          if (slots[k].inliers >= 3) offer(slots[k]);
          best_inliers = std::max(best_inliers, slots[k].inliers);
          break;
      }
    }
    result.iterations += b;
    if (best_inliers > 0) {
      const double w = static_cast<double>(best_inliers) / static_cast<double>(n);
      const double p_miss = 1.0 - w * w * w;  // one sample not all-inlier
      long estimate = p_miss <= 0 ? 0 : static_cast<long>(std::ceil(log_fail / std::log(p_miss)));
      if (!std::isfinite(static_cast<double>(estimate)) || estimate < 0) estimate = max_iterations;
      needed = std::min<long>(max_iterations, estimate);
      result.required_iterations = static_cast<int>(needed);
    }
  }
  if (top.empty()) return result;

  // Least-squares refit of each kept hypothesis on its inliers, weighted down toward the bound
  // (Tukey biweight of the distance) so the borderline matches pull less; a few rounds.
  std::vector<Candidate> refit;
  for (const Candidate& c : top) {
    Candidate r = c;
    for (int round = 0; round < 5; ++round) {
      std::vector<int> which;
      std::vector<double> d2;
      count_inliers(r.transform, cs, ct, max_d2, &which, &d2);
      if (which.size() < 3) break;
      std::vector<Eigen::Vector3d> s, t;
      std::vector<double> w;
      for (size_t i = 0; i < which.size(); ++i) {
        s.push_back(cs[which[i]]);
        t.push_back(ct[which[i]]);
        const double u = 1.0 - d2[i] / max_d2;
        w.push_back(std::max(u * u, 1e-6));
      }
      Eigen::Isometry3d next;
      if (!fit_rigid(s, t, w, &next)) break;
      const Counted after = count_inliers(next, cs, ct, max_d2);
      if (after.inliers < r.inliers) break;
      const bool converged = rotation_difference_deg(next, r.transform) < 1e-4 &&
                             (next.translation() - r.transform.translation()).norm() < 1e-6 * distinct_shift;
      r.transform = next;
      r.inliers = after.inliers;
      r.sse = after.sse;
      if (converged) break;
    }
    bool duplicate = false;
    for (Candidate& e : refit) {
      if (same_hypothesis(e.transform, r.transform)) {
        if (better(r, e)) e = r;
        duplicate = true;
        break;
      }
    }
    if (!duplicate) refit.push_back(r);
  }
  std::sort(refit.begin(), refit.end(), better);
  if (refit.size() > static_cast<size_t>(std::max(1, options.max_hypotheses)))
    refit.resize(std::max(1, options.max_hypotheses));
  for (const Candidate& c : refit)
    result.hypotheses.push_back(
        RansacHypothesis{c.transform, c.inliers, c.inliers > 0 ? std::sqrt(c.sse / c.inliers) : 0.0});
  result.found = true;
  result.transform = refit.front().transform;
  result.inliers = refit.front().inliers;
  result.inlier_rmse = result.hypotheses.front().inlier_rmse;
  count_inliers(result.transform, cs, ct, max_d2, &result.inlier_indices);
  return result;
}

}  // namespace s2m::align
