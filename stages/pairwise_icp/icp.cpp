// Pairwise ICP: the coarse-to-fine loop with its rejection steps, IRLS kernels, termination
// criteria and Besl-McKay acceleration (the options and their resolution: icp_options.cpp).
#include "stages/pairwise_icp/icp.h"

#include <omp.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <limits>
#include <random>

#include "config/yaml_util.h"
#include "pipeline/core/errors.h"
#include "pipeline/core/math.h"
#include "pipeline/core/robust_stats.h"
#include "pipeline/core/voxel_grid.h"

namespace s2m::icp {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
// Partial sums cover fixed runs of this many points and are combined in run order, so the
// floating-point result does not depend on how OpenMP hands runs to threads.
constexpr size_t kChunk = 256;
// RANSAC scores each hypothesis on at most this many evenly spaced candidates (then classifies all).
constexpr size_t kRansacScoreSamples = 2048;
// Besl-McKay: successive updates count as "consistent" within this angle; jumps stay below
// kMaxJump x the last update (both values from Besl & McKay 1992).
constexpr double kAccelerationAngleDeg = 10.0;
constexpr double kMaxJump = 25.0;

double rad(double deg) { return deg * kPi / 180.0; }

// OpenMP loop over [0, n) with a static schedule; a plain loop for one thread.
template <class F>
void parallel_for(size_t n, int threads, F&& f) {
  const long count = static_cast<long>(n);
#pragma omp parallel for schedule(static) num_threads(threads) if (threads > 1)
  for (long i = 0; i < count; ++i) f(static_cast<size_t>(i));
}

size_t chunk_count(size_t n) { return (n + kChunk - 1) / kChunk; }

// Median of |values| over the entries flagged valid (not NaN); uses `scratch`. 0 when none.
double median_abs(const std::vector<double>& residual, size_t n, std::vector<double>* scratch) {
  scratch->clear();
  for (size_t i = 0; i < n; ++i)
    if (!std::isnan(residual[i])) scratch->push_back(std::fabs(residual[i]));
  return upper_median(*scratch);
}

// Everything one chunk of correspondences contributes.
struct ChunkSum {
  NormalEquations6 equations;  // point_to_plane, symmetric
  PairMoments moments;         // point_to_point
  double squared_residuals = 0;
  size_t inliers = 0;
};

// Pose as a 6-vector for Besl-McKay extrapolation: (radius x rotation vector, moved centroid), so
// both halves are lengths and a step's norm bounds how far any source point moved.
using State = Vector6d;

State pose_state(const Eigen::Isometry3d& t, const Eigen::Vector3d& centroid, double radius) {
  const Eigen::AngleAxisd aa(t.linear());
  State x;
  x.head<3>() = radius * aa.angle() * aa.axis();
  x.tail<3>() = t * centroid;
  return x;
}

Eigen::Isometry3d state_pose(const State& x, const Eigen::Vector3d& centroid, double radius) {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  t.linear() = rotation_from_vector(x.head<3>() / radius);
  t.translation() = x.tail<3>() - t.linear() * centroid;
  return t;
}

// Besl & McKay's extrapolation. `x` holds the last three measured states (oldest first) with
// their mean squared errors `e`; `next` is the state the solver just produced. Returns the jump
// length along the last update (0 = no jump).
double acceleration_step(const std::array<State, 3>& x, const std::array<double, 3>& e, const State& next) {
  const State d0 = x[1] - x[0], d1 = x[2] - x[1], d2 = next - x[2];
  const double n0 = d0.norm(), n1 = d1.norm(), n2 = d2.norm();
  if (!(n0 > 0 && n1 > 0 && n2 > 0)) return 0.0;
  const double cos_max = std::cos(rad(kAccelerationAngleDeg));
  if (d0.dot(d1) < cos_max * n0 * n1 || d1.dot(d2) < cos_max * n1 * n2) return 0.0;
  // Arc length along the path, 0 at `next`.
  const double v2 = -n2, v1 = v2 - n1, v0 = v1 - n0;
  double best = kInf;
  // Linear: the zero crossing of the line through the two newest errors.
  const double slope = (e[2] - e[1]) / (v2 - v1);
  if (slope < 0) {
    const double v = v2 - e[2] / slope;
    if (v > 0) best = std::min(best, v);
  }
  // Parabolic: the vertex of the parabola through the three errors, when it is a minimum.
  const double s01 = (e[1] - e[0]) / (v1 - v0), s12 = (e[2] - e[1]) / (v2 - v1);
  const double a = (s12 - s01) / (v2 - v0);
  if (a > 0) {
    const double b = s12 - a * (v1 + v2);
    const double v = -b / (2 * a);
    if (v > 0) best = std::min(best, v);
  }
  if (!std::isfinite(best)) return 0.0;
  return std::min(best, kMaxJump * n2);
}

// Which source points sit within max_distance of their nearest target point, and the partial sums
// the result reports (fitness, rmse, information matrix), in chunk order.
struct Evaluation {
  size_t matched = 0;
  double squared_distances = 0;
  Matrix6d information = Matrix6d::Zero();
  Matrix6d plane_information = Matrix6d::Zero();  // only with target normals
};

// `normals`: the target's, or empty (then plane_information stays zero).
Evaluation evaluate(const std::vector<Eigen::Vector3f>& target, const std::vector<Eigen::Vector3f>& normals,
                    const std::vector<int>& nn, const std::vector<float>& d2, size_t n, double max_distance,
                    int threads) {
  const bool with_normals = !normals.empty();
  const double max_d2 = max_distance * max_distance;
  std::vector<Evaluation> chunks(chunk_count(n));
  parallel_for(chunks.size(), threads, [&](size_t c) {
    Evaluation acc;
    const size_t end = std::min(n, (c + 1) * kChunk);
    for (size_t i = c * kChunk; i < end; ++i) {
      if (nn[i] < 0 || !(d2[i] <= max_d2)) continue;
      ++acc.matched;
      acc.squared_distances += d2[i];
      // G = [-[q]x | I]; G^T G = [[|q|^2 I - q q^T, [q]x], [-[q]x, I]].
      const Eigen::Vector3d q = target[nn[i]].cast<double>();
      Eigen::Matrix3d qx;
      qx << 0, -q.z(), q.y(), q.z(), 0, -q.x(), -q.y(), q.x(), 0;
      acc.information.topLeftCorner<3, 3>() +=
          q.squaredNorm() * Eigen::Matrix3d::Identity() - q * q.transpose();
      acc.information.topRightCorner<3, 3>() += qx;
      acc.information.bottomLeftCorner<3, 3>() -= qx;
      acc.information.bottomRightCorner<3, 3>() += Eigen::Matrix3d::Identity();
      if (with_normals) {
        // J = (q x n, n): d(n . (T p - q)) for a motion (w, t) applied in the target frame.
        const Eigen::Vector3d nq = normals[nn[i]].cast<double>();
        Vector6d jac;
        jac << q.cross(nq), nq;
        acc.plane_information.selfadjointView<Eigen::Lower>().rankUpdate(jac);
      }
    }
    chunks[c] = acc;
  });
  Evaluation total;
  for (const auto& c : chunks) {
    total.matched += c.matched;
    total.squared_distances += c.squared_distances;
    total.information += c.information;
    total.plane_information += c.plane_information;
  }
  // rankUpdate filled the lower triangle only.
  total.plane_information = total.plane_information.selfadjointView<Eigen::Lower>();
  return total;
}

void transform_points(const std::vector<Eigen::Vector3f>& in, const Eigen::Isometry3d& t,
                      std::vector<Eigen::Vector3f>* out, int threads) {
  const Eigen::Matrix3f r = t.linear().cast<float>();
  const Eigen::Vector3f tr = t.translation().cast<float>();
  out->resize(in.size());
  Eigen::Vector3f* o = out->data();
  parallel_for(in.size(), threads, [&](size_t i) { o[i] = r * in[i] + tr; });
}

[[noreturn]] void fail(const std::string& message) { throw StageError(kStageName, message); }

}  // namespace

// ---- results ------------------------------------------------------------------------------------

const char* termination_reason_name(TerminationReason reason) {
  switch (reason) {
    case TerminationReason::kTransformationEpsilon:
      return "transformation_epsilon";
    case TerminationReason::kFitnessEpsilon:
      return "euclidean_fitness_epsilon";
    case TerminationReason::kMaxIterations:
      return "max_iterations";
    case TerminationReason::kTooFewCorrespondences:
      return "too_few_correspondences";
  }
  return "?";
}

std::string IcpResult::brief() const {
  return std::string(converged ? "converged" : "not converged") + " (" +
         termination_reason_name(termination) + ") after " + std::to_string(iterations) +
         " iterations: fitness " + format_number(fitness) + ", rmse " + format_number(inlier_rmse);
}

// ---- helpers -------------------------------------------------------------------------------------

void voxel_subsample(const std::vector<Eigen::Vector3f>& points, const std::vector<Eigen::Vector3f>& normals,
                     double voxel, std::vector<Eigen::Vector3f>* out_points,
                     std::vector<Eigen::Vector3f>* out_normals) {
  const bool with_normals = !normals.empty() && normals.size() == points.size();
  const VoxelGroups cells = voxel_groups(points, voxel);
  out_points->clear();
  out_normals->clear();
  for (size_t c = 0; c < cells.size(); ++c) {
    Eigen::Vector3d p = Eigen::Vector3d::Zero(), n = Eigen::Vector3d::Zero();
    for (size_t j = cells.begin[c]; j < cells.begin[c + 1]; ++j) {
      p += points[cells.order[j]].cast<double>();
      if (with_normals) n += normals[cells.order[j]].cast<double>();
    }
    out_points->push_back((p / static_cast<double>(cells.begin[c + 1] - cells.begin[c])).cast<float>());
    if (with_normals) {
      const double len = n.norm();
      out_normals->push_back(len > 0 ? Eigen::Vector3f((n / len).cast<float>()) : Eigen::Vector3f::Zero());
    }
  }
}

std::vector<uint8_t> boundary_points(const PointCloud& cloud, const KdTree& tree, double radius,
                                     double gap_deg, int threads) {
  if (tree.size() != cloud.size()) fail("boundary_points: the KD-tree does not index the cloud");
  std::vector<uint8_t> flags(cloud.size(), 0);
  if (!cloud.has_normals() || cloud.empty()) return flags;
  constexpr int kNeighbors = 17;  // the point itself and 16 others
  const double kLineGap = rad(120);  // two gaps this wide: the neighbours lie along one line
  std::vector<int> nn;
  std::vector<float> d2;
  tree.knn(cloud.points.data(), cloud.size(), kNeighbors, &nn, &d2, threads);
  const float r2 = static_cast<float>(radius * radius);
  const double gap_limit = rad(gap_deg);
  parallel_for(cloud.size(), threads, [&](size_t i) {
    const Eigen::Vector3d n = cloud.normals[i].cast<double>();
    // Any orthonormal tangent frame: the largest gap does not depend on where angles start.
    const Eigen::Vector3d u = n.unitOrthogonal();
    const Eigen::Vector3d v = n.cross(u);
    std::array<double, kNeighbors> angle;
    int count = 0;
    for (int k = 0; k < kNeighbors; ++k) {
      const int j = nn[i * kNeighbors + k];
      if (j < 0 || static_cast<size_t>(j) == i || !(d2[i * kNeighbors + k] <= r2)) continue;
      const Eigen::Vector3d d = (cloud.points[j] - cloud.points[i]).cast<double>();
      const double x = d.dot(u), y = d.dot(v);
      if (x == 0 && y == 0) continue;  // a duplicate point has no direction
      angle[count++] = std::atan2(y, x);
    }
    if (count < 3) {
      flags[i] = 1;
      return;
    }
    std::sort(angle.begin(), angle.begin() + count);
    // The two widest gaps: neighbours on both sides of the point along one line (a LiDAR ring, a
    // profile scanner's line, sparser across than the radius) leave two, and say nothing about
    // where the surface ends across the line, so such a point is not flagged.
    double widest = angle[0] + 2 * kPi - angle[count - 1], second = 0;
    for (int k = 1; k < count; ++k) {
      const double gap = angle[k] - angle[k - 1];
      if (gap > widest) {
        second = widest;
        widest = gap;
      } else if (gap > second) {
        second = gap;
      }
    }
    flags[i] = widest > gap_limit && second <= kLineGap ? 1 : 0;
  });
  return flags;
}

Matrix6d information_matrix(const std::vector<Eigen::Vector3f>& source,
                            const std::vector<Eigen::Vector3f>& target, const KdTree& target_tree,
                            const Eigen::Isometry3d& transform, double max_distance, int threads) {
  if (target_tree.size() != target.size()) fail("information_matrix: the KD-tree does not index the target");
  std::vector<Eigen::Vector3f> moved;
  transform_points(source, transform, &moved, threads);
  std::vector<int> nn;
  std::vector<float> d2;
  target_tree.knn_within(moved.data(), moved.size(), 1, static_cast<float>(max_distance), &nn, &d2, threads);
  return evaluate(target, {}, nn, d2, moved.size(), max_distance, threads).information;
}

// ---- ICP -----------------------------------------------------------------------------------------

namespace {

// Buffers sized once for the largest level and reused by every iteration.
struct Buffers {
  std::vector<Eigen::Vector3f> moved;
  std::vector<Eigen::Vector3f> moved_normals;  // normal shooting only
  std::vector<int> nn;
  std::vector<float> d2;
  std::vector<double> residual;  // NaN = no correspondence or rejected
  std::vector<double> scratch;
  std::vector<uint32_t> candidates;
  std::vector<ChunkSum> chunks;

  void reserve(size_t n) {
    moved.reserve(n);
    nn.reserve(n);
    d2.reserve(n);
    residual.reserve(n);
    scratch.reserve(n);
    candidates.reserve(n);
    chunks.reserve(chunk_count(n));
  }
};

// Keeps the `keep` smallest |residual| (ties resolved by index), rejecting the rest.
void trim(std::vector<double>& residual, size_t n, size_t keep, std::vector<double>* scratch) {
  scratch->clear();
  for (size_t i = 0; i < n; ++i)
    if (!std::isnan(residual[i])) scratch->push_back(std::fabs(residual[i]));
  if (keep >= scratch->size() || keep == 0) return;
  auto kth = scratch->begin() + static_cast<std::ptrdiff_t>(keep - 1);
  std::nth_element(scratch->begin(), kth, scratch->end());
  const double threshold = *kth;
  size_t below = 0;
  for (double v : *scratch) below += v < threshold ? 1 : 0;
  size_t ties_left = keep - below;  // entries equal to the threshold that still fit, in index order
  for (size_t i = 0; i < n; ++i) {
    if (std::isnan(residual[i])) continue;
    const double a = std::fabs(residual[i]);
    if (a < threshold) continue;
    if (a == threshold && ties_left > 0) {
      --ties_left;
      continue;
    }
    residual[i] = std::numeric_limits<double>::quiet_NaN();
  }
}

// RANSAC over the surviving pairs (moved[i], target[nn[i]]): 3-pair SVD hypotheses scored on an
// evenly spaced subset; pairs farther than `threshold` from the best hypothesis are rejected.
void ransac_reject(std::vector<double>& residual, size_t n, const std::vector<Eigen::Vector3f>& moved,
                   const std::vector<int>& nn, const std::vector<Eigen::Vector3f>& target, double threshold,
                   int hypotheses, uint64_t seed, std::vector<uint32_t>* candidates, int threads) {
  candidates->clear();
  for (size_t i = 0; i < n; ++i)
    if (!std::isnan(residual[i])) candidates->push_back(static_cast<uint32_t>(i));
  const size_t m = candidates->size();
  if (m < 3) return;
  const size_t stride = std::max<size_t>(1, m / kRansacScoreSamples);
  const float t2 = static_cast<float>(threshold * threshold);
  auto supports = [&](const Eigen::Matrix3f& r, const Eigen::Vector3f& t, uint32_t i) {
    return (r * moved[i] + t - target[nn[i]]).squaredNorm() <= t2;
  };
  // Hypotheses are drawn serially (one generator, fixed order), scored in parallel into their own
  // slots, and the first best one wins: the choice does not depend on the thread count.
  struct Hypothesis {
    Eigen::Matrix3f r = Eigen::Matrix3f::Identity();
    Eigen::Vector3f t = Eigen::Vector3f::Zero();
    long score = -1;  // -1: degenerate sample, not scored
  };
  std::vector<Hypothesis> hyp(static_cast<size_t>(hypotheses));
  std::mt19937_64 rng(seed);
  for (auto& h : hyp) {
    uint32_t pick[3];
    for (auto& p : pick) p = (*candidates)[rng() % m];
    const Eigen::Vector3d a = moved[pick[0]].cast<double>();
    const Eigen::Vector3d e1 = moved[pick[1]].cast<double>() - a, e2 = moved[pick[2]].cast<double>() - a;
    // A (nearly) collinear sample leaves the rotation about its line free.
    if (!(e1.cross(e2).norm() > 1e-3 * e1.norm() * e2.norm())) continue;
    PairMoments sample;
    for (uint32_t p : pick) sample.add(moved[p].cast<double>() - a, target[nn[p]].cast<double>() - a, 1.0);
    const Eigen::Isometry3d local = solve_svd(sample);
    // Back from coordinates about `a` to absolute ones: x -> R (x - a) + a + t.
    h.r = local.linear().cast<float>();
    h.t = (local.translation() + a - local.linear() * a).cast<float>();
    h.score = 0;
  }
  const size_t samples = (m + stride - 1) / stride;
  parallel_for(hyp.size(), threads, [&](size_t k) {
    Hypothesis& h = hyp[k];
    if (h.score < 0) return;
    long score = 0;
    for (size_t s = 0; s < samples; ++s) score += supports(h.r, h.t, (*candidates)[s * stride]) ? 1 : 0;
    h.score = score;
  });
  long best_score = -1;
  Eigen::Matrix3f best_r = Eigen::Matrix3f::Identity();
  Eigen::Vector3f best_t = Eigen::Vector3f::Zero();
  for (const auto& h : hyp) {
    if (h.score > best_score) {
      best_score = h.score;
      best_r = h.r;
      best_t = h.t;
    }
  }
  if (best_score < 0) return;
  parallel_for(m, threads, [&](size_t k) {
    const uint32_t i = (*candidates)[k];
    if (!supports(best_r, best_t, i)) residual[i] = std::numeric_limits<double>::quiet_NaN();
  });
}

}  // namespace

IcpResult align(const PointCloud& source, const PointCloud& target, const KdTree& target_tree,
                const Eigen::Isometry3d& initial_guess, const ResolvedIcpOptions& settings,
                const CancelToken* cancel) {
  return align(source, target, target_tree, initial_guess, settings, std::vector<uint8_t>(), cancel);
}

namespace {

// What every iteration reads: the options, the target, and the rules derived from them once.
// Where each moved source point finds its partner: the nearest point of a target cloud, or the
// closest point on a mesh. search() sets nn[i] to the partner's index into points() and normals()
// (-1: none within the distance) and d2[i] to its squared distance; one call per iteration.
class Partners {
 public:
  virtual ~Partners() = default;
  virtual void search(const std::vector<Eigen::Vector3f>& moved, double distance, std::vector<int>* nn,
                      std::vector<float>* d2, int threads) = 0;
  virtual const std::vector<Eigen::Vector3f>& points() const = 0;
  virtual const std::vector<Eigen::Vector3f>& normals() const = 0;  // empty without normals
  // Per partner, 1 = on the target's border (rejected); nullptr when borders are not rejected.
  virtual const uint8_t* border() const = 0;
  // Per partner, L with L L^T = the partner's information (ndt's voxels); nullptr otherwise.
  virtual const Eigen::Matrix3f* whitening() const { return nullptr; }
  // Whether search() needs the moved source normals (given by use_normals before each search).
  virtual bool needs_normals() const { return false; }
  virtual void use_normals(const std::vector<Eigen::Vector3f>* /*moved_normals*/) {}
};

// The nearest target point, through the target's KD-tree.
// Partners among the target cloud's own points, with its boundary flags (nullptr: not rejected).
class TargetPointPartners : public Partners {
 public:
  TargetPointPartners(const PointCloud& target, const uint8_t* boundary)
      : target_(target), boundary_(boundary) {}
  const std::vector<Eigen::Vector3f>& points() const final { return target_.points; }
  const std::vector<Eigen::Vector3f>& normals() const final { return target_.normals; }
  const uint8_t* border() const final { return boundary_; }

 protected:
  const PointCloud& target_;

 private:
  const uint8_t* boundary_;
};

class CloudPartners final : public TargetPointPartners {
 public:
  CloudPartners(const PointCloud& target, const KdTree& tree, const uint8_t* boundary)
      : TargetPointPartners(target, boundary), tree_(tree) {}
  void search(const std::vector<Eigen::Vector3f>& moved, double distance, std::vector<int>* nn,
              std::vector<float>* d2, int threads) override {
    tree_.knn_within(moved.data(), moved.size(), 1, static_cast<float>(distance), nn, d2, threads);
  }

 private:
  const KdTree& tree_;
};

// Normal shooting (Chen & Medioni 1992, as a nearest-neighbour search): of the kShootNeighbors
// target points nearest the moved source point within the distance, the one nearest the line
// through it along its normal; ties go to the nearer point. Follows the surface where the closest
// point slides along it (a source point off a curved target's edge).
constexpr int kShootNeighbors = 8;

class ShootingPartners final : public TargetPointPartners {
 public:
  ShootingPartners(const PointCloud& target, const KdTree& tree, const uint8_t* boundary)
      : TargetPointPartners(target, boundary), tree_(tree) {}
  bool needs_normals() const override { return true; }
  void use_normals(const std::vector<Eigen::Vector3f>* moved_normals) override {
    normals_in_ = moved_normals;
  }
  void search(const std::vector<Eigen::Vector3f>& moved, double distance, std::vector<int>* nn,
              std::vector<float>* d2, int threads) override {
    const size_t n = moved.size();
    tree_.knn_within(moved.data(), n, kShootNeighbors, static_cast<float>(distance), &candidates_, &squared_,
                     threads);
    nn->resize(n);
    d2->resize(n);
    const std::vector<Eigen::Vector3f>& np = *normals_in_;
    for (size_t i = 0; i < n; ++i) {
      int best = -1;
      float best_off = std::numeric_limits<float>::infinity(), best_d2 = 0;
      for (int k = 0; k < kShootNeighbors; ++k) {
        const int j = candidates_[i * kShootNeighbors + k];
        if (j < 0) break;
        const Eigen::Vector3f v = target_.points[j] - moved[i];
        const float off = v.cross(np[i]).squaredNorm();  // squared distance to the line
        if (off < best_off) best = j, best_off = off, best_d2 = squared_[i * kShootNeighbors + k];
      }
      (*nn)[i] = best;
      (*d2)[i] = best < 0 ? std::numeric_limits<float>::infinity() : best_d2;
    }
  }

 private:
  const KdTree& tree_;
  const std::vector<Eigen::Vector3f>* normals_in_ = nullptr;
  std::vector<int> candidates_;
  std::vector<float> squared_;
};

// Projective association (Blais & Levine 1995; KinectFusion's): the moved source point is projected
// into the target's range image (its SensorProjection) and its partner is the nearest target point
// among those that project into the same bucket or the 8 around it; no KD-tree. A bucket is
// sqrt(native cells / target points) pixels wide, so that it holds about one point of the
// downsampled target.
class ProjectivePartners final : public TargetPointPartners {
 public:
  ProjectivePartners(const PointCloud& target, const uint8_t* boundary, int threads)
      : TargetPointPartners(target, boundary), projection_(*target.projection) {
    const size_t n = target.size();
    bucket_ = std::max(1.0, std::sqrt(static_cast<double>(projection_.cells) / static_cast<double>(n)));
    bucket_cols_ = std::max(1, static_cast<int>(std::ceil(projection_.cols / bucket_)));
    bucket_rows_ = std::max(1, static_cast<int>(std::ceil(projection_.rows / bucket_)));
    std::vector<int64_t> home(n);
#pragma omp parallel for num_threads(threads) schedule(static)
    for (size_t i = 0; i < n; ++i) home[i] = bucket_of(target.points[i].cast<double>());
    start_.assign(static_cast<size_t>(bucket_cols_) * bucket_rows_ + 1, 0);
    for (const int64_t b : home)
      if (b >= 0) ++start_[static_cast<size_t>(b) + 1];
    for (size_t b = 1; b < start_.size(); ++b) start_[b] += start_[b - 1];
    members_.resize(start_.back());
    std::vector<uint32_t> fill(start_.begin(), start_.end() - 1);
    for (size_t i = 0; i < n; ++i)
      if (home[i] >= 0) members_[fill[static_cast<size_t>(home[i])]++] = static_cast<int32_t>(i);
  }
  void search(const std::vector<Eigen::Vector3f>& moved, double distance, std::vector<int>* nn,
              std::vector<float>* d2, int threads) override {
    const size_t n = moved.size();
    nn->resize(n);
    d2->resize(n);
    const float max_d2 = std::isfinite(distance) ? static_cast<float>(distance * distance)
                                                 : std::numeric_limits<float>::infinity();
#pragma omp parallel for num_threads(threads) schedule(static)
    for (size_t i = 0; i < n; ++i) {
      int best = -1;
      float best_d2 = std::numeric_limits<float>::infinity();
      const std::optional<Eigen::Vector2d> uv = projection_.project(moved[i].cast<double>());
      if (uv) {
        const int bx = column_bucket(uv->x()), by = row_bucket(uv->y());
        for (int y = std::max(by - 1, 0); y <= std::min(by + 1, bucket_rows_ - 1); ++y)
          for (int dx = -1; dx <= 1; ++dx) {
            int x = bx + dx;
            if (projection_.periodic) x = (x + bucket_cols_) % bucket_cols_;
            if (x < 0 || x >= bucket_cols_) continue;
            const size_t b = static_cast<size_t>(y) * bucket_cols_ + x;
            for (uint32_t k = start_[b]; k < start_[b + 1]; ++k) {
              const int32_t j = members_[k];
              const float q = (target_.points[j] - moved[i]).squaredNorm();
              if (q < best_d2 || (q == best_d2 && j < best)) best = j, best_d2 = q;
            }
          }
      }
      if (best >= 0 && !(best_d2 <= max_d2)) best = -1;
      (*nn)[i] = best;
      (*d2)[i] = best < 0 ? std::numeric_limits<float>::infinity() : best_d2;
    }
  }

 private:
  int column_bucket(double u) const {
    return std::clamp(static_cast<int>(std::floor((u + 0.5) / bucket_)), 0, bucket_cols_ - 1);
  }
  int row_bucket(double v) const {
    return std::clamp(static_cast<int>(std::floor((v + 0.5) / bucket_)), 0, bucket_rows_ - 1);
  }
  int64_t bucket_of(const Eigen::Vector3d& p) const {
    const std::optional<Eigen::Vector2d> uv = projection_.project(p);
    if (!uv) return -1;
    return static_cast<int64_t>(row_bucket(uv->y())) * bucket_cols_ + column_bucket(uv->x());
  }

  const SensorProjection& projection_;
  double bucket_ = 1;
  int bucket_cols_ = 1, bucket_rows_ = 1;
  std::vector<uint32_t> start_;
  std::vector<int32_t> members_;
};

// The closest point on a mesh's triangles (Besl & McKay's point-to-entity matching): partner i is
// moved point i's, with its face's normal.
class MeshPartners final : public Partners {
 public:
  MeshPartners(const MeshClosestPoints& mesh, bool reject_border)
      : mesh_(mesh), reject_border_(reject_border) {}
  void search(const std::vector<Eigen::Vector3f>& moved, double distance, std::vector<int>* nn,
              std::vector<float>* d2, int threads) override {
    mesh_.closest(moved.data(), moved.size(), &points_, &normals_, d2, reject_border_ ? &border_ : nullptr,
                  threads);
    const float max_d2 = static_cast<float>(distance * distance);
    nn->resize(moved.size());
    for (size_t i = 0; i < moved.size(); ++i) (*nn)[i] = (*d2)[i] <= max_d2 ? static_cast<int>(i) : -1;
  }
  const std::vector<Eigen::Vector3f>& points() const override { return points_; }
  const std::vector<Eigen::Vector3f>& normals() const override { return normals_; }
  const uint8_t* border() const override { return reject_border_ ? border_.data() : nullptr; }

 private:
  const MeshClosestPoints& mesh_;
  bool reject_border_;
  std::vector<Eigen::Vector3f> points_, normals_;
  std::vector<uint8_t> border_;
};

// The target as normal distributions (NDT, Biber & Strasser 2003): the cells of the voxel grid
// (voxel_grid.h, so they move with the target) holding at least kNdtMinPoints points, each with its
// points' mean and covariance. A source point's partner is the nearest cell mean within the
// correspondence distance (and at least one cell edge). The covariance's eigenvalues are held to at
// least kNdtMinEigen x the largest (a flat cell stays invertible), and its inverse is scaled by the
// smallest of them, so that the residual is the offset across a flat cell in scan units. A cell's
// normal (for the normal-angle check) is its points' mean normal.
constexpr size_t kNdtMinPoints = 6;
constexpr double kNdtMinEigen = 1e-3;

class VoxelPartners final : public Partners {
 public:
  VoxelPartners(const PointCloud& target, double voxel, int threads) : voxel_(voxel) {
    const VoxelGroups cells = voxel_groups(target.points, voxel, threads);
    const bool normals = target.has_normals();
    for (size_t g = 0; g < cells.size(); ++g) {
      const size_t n = cells.begin[g + 1] - cells.begin[g];
      if (n < kNdtMinPoints) continue;
      Eigen::Vector3d mean = Eigen::Vector3d::Zero(), normal = Eigen::Vector3d::Zero();
      for (size_t k = cells.begin[g]; k < cells.begin[g + 1]; ++k) {
        mean += target.points[cells.order[k]].cast<double>();
        if (normals) normal += target.normals[cells.order[k]].cast<double>();
      }
      mean /= static_cast<double>(n);
      Eigen::Matrix3d cov = Eigen::Matrix3d::Zero();
      for (size_t k = cells.begin[g]; k < cells.begin[g + 1]; ++k) {
        const Eigen::Vector3d d = target.points[cells.order[k]].cast<double>() - mean;
        cov += d * d.transpose();
      }
      cov /= static_cast<double>(n - 1);
      const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(cov);
      const double top = eig.eigenvalues()(2);
      if (!(top > 0)) continue;
      const Eigen::Vector3d held = eig.eigenvalues().cwiseMax(kNdtMinEigen * top);
      // M = lambda_min Sigma^-1 = V diag(lambda_min / lambda_i) V^T, so L = V diag(sqrt(.)).
      const Eigen::Vector3d scale = (held(0) * held.cwiseInverse()).cwiseSqrt();
      const Eigen::Matrix3d l = eig.eigenvectors() * scale.asDiagonal();
      means_.push_back(mean.cast<float>());
      normals_.push_back(normal.norm() > 0 ? Eigen::Vector3f(normal.normalized().cast<float>())
                                           : Eigen::Vector3f::Zero());
      whitening_.push_back(l.cast<float>());
    }
    if (means_.empty())
      throw StageError(kStageName, "align: ndt: no voxel of the target holds " +
                                       std::to_string(kNdtMinPoints) +
                                       " points (ndt_voxel too small for the scan)");
    tree_ = std::make_unique<KdTree>(means_);
  }
  void search(const std::vector<Eigen::Vector3f>& moved, double distance, std::vector<int>* nn,
              std::vector<float>* d2, int threads) override {
    tree_->knn_within(moved.data(), moved.size(), 1, static_cast<float>(std::max(distance, voxel_)), nn, d2,
                      threads);
  }
  const std::vector<Eigen::Vector3f>& points() const override { return means_; }
  const std::vector<Eigen::Vector3f>& normals() const override { return normals_; }
  const uint8_t* border() const override { return nullptr; }
  const Eigen::Matrix3f* whitening() const override { return whitening_.data(); }

 private:
  double voxel_;
  std::vector<Eigen::Vector3f> means_, normals_;
  std::vector<Eigen::Matrix3f> whitening_;
  std::unique_ptr<KdTree> tree_;
};

struct Problem {
  const ResolvedIcpOptions& s;
  Partners& partners;
  bool need_source_normals;
  bool use_normal_angle;
  double cos_max_angle;
};

// A pyramid level's source: the cloud itself or its voxel subsample, with the centroid and radius
// its motions are taken about.
struct LevelSource {
  std::vector<Eigen::Vector3f> sub_points, sub_normals;
  const std::vector<Eigen::Vector3f>* points = nullptr;
  const std::vector<Eigen::Vector3f>* normals = nullptr;
  Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
  double radius = 0;
};

LevelSource level_source(const PointCloud& source, double voxel, bool with_normals) {
  static const std::vector<Eigen::Vector3f> kNoNormals;
  LevelSource l;
  if (voxel > 0) {
    voxel_subsample(source.points, with_normals ? source.normals : kNoNormals, voxel, &l.sub_points,
                    &l.sub_normals);
    l.points = &l.sub_points;
    l.normals = &l.sub_normals;
  } else {
    l.points = &source.points;
    l.normals = &source.normals;
  }
  // Rotations are linearised about the moved source centroid: well conditioned far from the
  // origin, and the centroid's displacement is the translation the epsilon criterion measures.
  for (const auto& p : *l.points) l.centroid += p.cast<double>();
  l.centroid /= static_cast<double>(l.points->size());
  for (const auto& p : *l.points) l.radius = std::max(l.radius, (p.cast<double>() - l.centroid).norm());
  l.radius = std::max(l.radius, 1e-12);
  return l;
}

// Correspondence search: each moved source point's nearest target point within `distance` and
// the metric's residual, NaN without a usable partner (none in reach, on the target's boundary,
// normals disagreeing). Returns how many points found a partner in reach.
size_t match(const Problem& pr, const LevelSource& src, const Eigen::Isometry3d& pose, double distance,
             Buffers* buf) {
  const ResolvedIcpOptions& s = pr.s;
  const int threads = s.threads;
  const size_t n = src.points->size();
  transform_points(*src.points, pose, &buf->moved, threads);
  if (pr.partners.needs_normals()) {
    const Eigen::Matrix3f r = pose.linear().cast<float>();
    buf->moved_normals.resize(n);
    for (size_t i = 0; i < n; ++i) buf->moved_normals[i] = r * (*src.normals)[i];
    pr.partners.use_normals(&buf->moved_normals);
  }
  pr.partners.search(buf->moved, distance, &buf->nn, &buf->d2, threads);
  const uint8_t* on_border = pr.partners.border();
  const float max_d2 = static_cast<float>(distance * distance);  // +inf without a limit
  const Eigen::Matrix3f rot = pose.linear().cast<float>();
  const Eigen::Vector3f* mv = buf->moved.data();
  const int* nn = buf->nn.data();
  const float* d2 = buf->d2.data();
  double* res = buf->residual.data();
  const std::vector<Eigen::Vector3f>& sn = *src.normals;
  const std::vector<Eigen::Vector3f>& tp = pr.partners.points();
  const std::vector<Eigen::Vector3f>& tn = pr.partners.normals();
  const Eigen::Matrix3f* wl = pr.partners.whitening();
  const Metric metric = s.options.metric;
  parallel_for(n, threads, [&](size_t i) {
    constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();
    const int j = nn[i];
    if (j < 0 || !(d2[i] <= max_d2) || (on_border && on_border[j])) {
      res[i] = kNaN;
      return;
    }
    Eigen::Vector3f np = Eigen::Vector3f::Zero();
    if (pr.need_source_normals) np = rot * sn[i];
    if (pr.use_normal_angle && np.dot(tn[j]) < pr.cos_max_angle) {
      res[i] = kNaN;
      return;
    }
    // point_to_point's residual is the distance the search measured; ndt's the whitened offset.
    if (metric == Metric::kNdt) {
      res[i] = static_cast<double>((wl[j].transpose() * (mv[i] - tp[j])).norm());
      return;
    }
    res[i] = metric == Metric::kPointToPoint
                 ? std::sqrt(static_cast<double>(d2[i]))
                 : residual(metric, (mv[i] - tp[j]).cast<double>(), np.cast<double>(), tn[j].cast<double>());
  });
  size_t matched = 0;
  for (size_t i = 0; i < n; ++i) matched += std::isnan(res[i]) ? 0 : 1;
  return matched;
}

// The rejection steps, in this order: k-sigma, trimming, RANSAC; each sets residuals to NaN.
void reject(const Problem& pr, size_t level, int iteration, size_t n, Buffers* buf) {
  const ResolvedIcpOptions& s = pr.s;
  std::vector<double>& res = buf->residual;
  if (s.options.outlier_k_sigma > 0) {
    const double limit = s.options.outlier_k_sigma * kMadToSigma * median_abs(res, n, &buf->scratch);
    for (size_t i = 0; i < n; ++i)
      if (std::fabs(res[i]) > limit) res[i] = std::numeric_limits<double>::quiet_NaN();
  }
  if (s.options.trim_fraction < 1) {
    size_t valid = 0;
    for (size_t i = 0; i < n; ++i) valid += std::isnan(res[i]) ? 0 : 1;
    trim(res, n, static_cast<size_t>(std::ceil(s.options.trim_fraction * static_cast<double>(valid))),
         &buf->scratch);
  }
  if (s.options.ransac_rejection) {
    const uint64_t sample_seed = static_cast<uint64_t>(s.options.seed) * 0x9E3779B97F4A7C15ull +
                                 (static_cast<uint64_t>(level) << 32) + static_cast<uint64_t>(iteration);
    ransac_reject(res, n, buf->moved, buf->nn, pr.partners.points(), s.ransac_threshold,
                  s.options.ransac_iterations, sample_seed, &buf->candidates, s.threads);
  }
}

// The IRLS kernel's parameter this iteration: the configured scale, raised to the tuning constant
// x robust sigma when adaptive; +inf (plain least squares) without a kernel or for all-zero residuals.
double kernel_scale_now(const ResolvedIcpOptions& s, size_t n, Buffers* buf) {
  if (s.options.kernel == RobustKernel::kNone) return kInf;
  double k = s.kernel_scale;
  if (s.options.adaptive_kernel_scale)
    k = std::max(k, kernel_tuning_constant(s.options.kernel) * kMadToSigma *
                        median_abs(buf->residual, n, &buf->scratch));
  return k > 0 ? k : kInf;
}

// The metric's weighted sums over the surviving correspondences, about c, in fixed chunks
// combined in chunk order.
ChunkSum accumulate(const Problem& pr, const LevelSource& src, const Eigen::Matrix3f& rot,
                    const Eigen::Vector3d& c, double kernel_scale, size_t n, Buffers* buf) {
  const ResolvedIcpOptions& s = pr.s;
  const Metric metric = s.options.metric;
  const bool weighted = s.options.kernel != RobustKernel::kNone;
  const double* res = buf->residual.data();
  const int* nn = buf->nn.data();
  const Eigen::Vector3f* mv = buf->moved.data();
  const std::vector<Eigen::Vector3f>& sn = *src.normals;
  const std::vector<Eigen::Vector3f>& tp = pr.partners.points();
  const std::vector<Eigen::Vector3f>& tn = pr.partners.normals();
  const Eigen::Matrix3f* wl = pr.partners.whitening();
  ChunkSum* chunks = buf->chunks.data();
  parallel_for(buf->chunks.size(), s.threads, [&](size_t ci) {
    ChunkSum acc;
    const size_t end = std::min(n, (ci + 1) * kChunk);
    for (size_t i = ci * kChunk; i < end; ++i) {
      const double r = res[i];
      if (std::isnan(r)) continue;
      const double w = weighted ? robust_weight(s.options.kernel, r, kernel_scale) : 1.0;
      acc.squared_residuals += r * r;
      ++acc.inliers;
      const int j = nn[i];
      const Eigen::Vector3d p = mv[i].cast<double>() - c;
      const Eigen::Vector3d q = tp[j].cast<double>() - c;
      if (metric == Metric::kPointToPoint) {
        acc.moments.add(p, q, w);
      } else if (metric == Metric::kNdt) {
        GeneralizedFactor::add_rows(&acc.equations, p, q, wl[j].cast<double>(), w);
      } else if (metric == Metric::kGeneralized) {
        Eigen::Matrix3d l;
        const Eigen::Vector3d np = Eigen::Vector3f(rot * sn[i]).cast<double>();
        if (!GeneralizedFactor::whitening(np, tn[j].cast<double>(), &l)) continue;
        GeneralizedFactor::add_rows(&acc.equations, p, q, l, w);
      } else {
        Eigen::Vector3d np = Eigen::Vector3d::Zero();
        if (metric == Metric::kSymmetric) np = Eigen::Vector3f(rot * sn[i]).cast<double>();
        acc.equations.add(linearize(metric, p, q, np, tn[j].cast<double>()), r, w);
      }
    }
    chunks[ci] = acc;
  });
  ChunkSum total;
  for (const ChunkSum& ch : buf->chunks) {
    total.squared_residuals += ch.squared_residuals;
    total.inliers += ch.inliers;
    total.moments.merge(ch.moments);
    total.equations.merge(ch.equations);
  }
  return total;
}

// The update as a motion in coordinates centred at c: point_to_point in closed form, the plane
// metrics by the Gauss-Newton step of their rows.
Eigen::Isometry3d solve_update(const IcpOptions& o, const ChunkSum& total) {
  if (o.metric == Metric::kPointToPoint)
    return o.point_to_point_solver == PointToPointSolver::kHorn ? solve_horn(total.moments)
                                                                : solve_svd(total.moments);
  return step_motion(o.metric, solve_normal_equations(total.equations));
}

// Besl-McKay acceleration across iterations of one level.
struct Accelerator {
  std::array<State, 3> history;
  std::array<double, 3> history_mse{};
  int size = 0;

  // Records the state before the update just made with its mse; when the last three updates were
  // consistent, returns true with `pose` moved along the path.
  bool step(const State& before, double mse, const LevelSource& src, Eigen::Isometry3d* pose) {
    if (size == 3) {  // shift the history by the state just measured
      history[0] = history[1];
      history[1] = history[2];
      history_mse[0] = history_mse[1];
      history_mse[1] = history_mse[2];
      size = 2;
    }
    history[size] = before;
    history_mse[size] = mse;
    ++size;
    if (size < 3) return false;
    const State next = pose_state(*pose, src.centroid, src.radius);
    const double jump = acceleration_step(history, history_mse, next);
    if (!(jump > 0)) return false;
    const State last = next - history[2];
    *pose = state_pose(next + last * (jump / last.norm()), src.centroid, src.radius);
    size = 0;  // a jump breaks the path: collect fresh consistent updates
    return true;
  }
};

}  // namespace

namespace {

// The ICP loop over any kind of partner, then the final evaluation at the pose reached.
IcpResult run_icp(const PointCloud& source, Partners& partners, Partners& evaluation, bool target_normals,
                  bool need_source_normals, bool use_normal_angle, const Eigen::Isometry3d& initial_guess,
                  const ResolvedIcpOptions& s, const CancelToken* cancel,
                  std::chrono::steady_clock::time_point start) {
  const int threads = s.threads;
  const Problem pr{s, partners, need_source_normals, use_normal_angle,
                   std::cos(rad(s.options.max_normal_angle_deg))};

  IcpResult result;
  Eigen::Isometry3d pose = initial_guess;
  Buffers buf;
  buf.reserve(source.size());
  const size_t level_count = s.level_voxel_sizes.size();
  const double finest_voxel = s.level_voxel_sizes.back();
  double last_distance = s.max_correspondence_distance;
  TerminationReason reason = TerminationReason::kMaxIterations;

  for (size_t level = 0; level < level_count; ++level) {
    const double voxel = s.level_voxel_sizes[level];
    const LevelSource src = level_source(source, voxel, need_source_normals);
    const size_t n = src.points->size();
    const double scale = (voxel > 0 && finest_voxel > 0) ? voxel / finest_voxel : 1.0;
    double distance = s.max_correspondence_distance * scale;
    const double min_distance = std::min(distance, s.min_correspondence_distance * scale);
    buf.residual.assign(n, 0.0);
    buf.chunks.resize(chunk_count(n));
    Accelerator accelerator;
    double previous_mse = std::numeric_limits<double>::quiet_NaN();
    // The pose before the previous update: ICP can settle into a cycle between two correspondence
    // sets whose steps never shrink, and the pose that returns to within epsilon has converged.
    Eigen::Isometry3d two_back = Eigen::Isometry3d::Identity();
    bool has_two_back = false;
    TerminationReason level_reason = TerminationReason::kMaxIterations;

    for (int it = 0; it < s.options.max_iterations; ++it) {
      if (cancel) cancel->check();
      last_distance = distance;
      const Eigen::Vector3d c = pose * src.centroid;
      IcpIteration record;
      record.level = static_cast<int>(level);
      record.iteration = it;
      record.max_distance = distance;
      record.correspondences = match(pr, src, pose, distance, &buf);
      reject(pr, level, it, n, &buf);
      const double kernel_scale = kernel_scale_now(s, n, &buf);
      const ChunkSum total = accumulate(pr, src, pose.linear().cast<float>(), c, kernel_scale, n, &buf);
      record.inliers = total.inliers;
      record.kernel_scale = std::isfinite(kernel_scale) ? kernel_scale : 0.0;
      record.mse = total.inliers > 0 ? total.squared_residuals / static_cast<double>(total.inliers) : 0.0;
      if (total.inliers < static_cast<size_t>(s.options.min_correspondences)) {
        result.trace.push_back(record);
        level_reason = TerminationReason::kTooFewCorrespondences;
        break;
      }

      const Eigen::Isometry3d local = solve_update(s.options, total);
      const Eigen::Isometry3d update = about(local, c);
      const State before = pose_state(pose, src.centroid, src.radius);
      const Eigen::Isometry3d one_back = pose;
      pose = update * pose;
      record.update_rotation_deg = rotation_angle_deg(local.linear());
      record.update_translation = (update * c - c).norm();
      ++result.iterations;

      const auto within_epsilon = [&](const Eigen::Isometry3d& motion) {
        return rotation_angle_deg(motion.linear()) <= s.options.rotation_epsilon_deg &&
               (motion * c - c).norm() <= s.transformation_epsilon;
      };
      const bool small_update = within_epsilon(update) ||
                                (has_two_back && within_epsilon(pose * two_back.inverse()));
      two_back = one_back;
      has_two_back = true;
      const bool flat_error =
          s.options.euclidean_fitness_epsilon > 0 && !std::isnan(previous_mse) &&
          std::fabs(previous_mse - record.mse) <= s.options.euclidean_fitness_epsilon * previous_mse;
      if (small_update || flat_error) {
        result.trace.push_back(record);
        level_reason =
            small_update ? TerminationReason::kTransformationEpsilon : TerminationReason::kFitnessEpsilon;
        break;
      }
      previous_mse = record.mse;
      if (s.options.accelerate && it + 1 < s.options.max_iterations &&
          accelerator.step(before, record.mse, src, &pose)) {
        record.accelerated = true;
        has_two_back = false;
      }
      result.trace.push_back(record);
      distance = std::max(min_distance, distance * s.options.correspondence_distance_decay);
    }
    if (level + 1 == level_count) reason = level_reason;
  }

  // Final evaluation on every source point at the final pose (Open3D's fitness, rmse, information).
  transform_points(source.points, pose, &buf.moved, threads);
  evaluation.search(buf.moved, last_distance, &buf.nn, &buf.d2, threads);
  static const std::vector<Eigen::Vector3f> kNone;
  const Evaluation eval = evaluate(evaluation.points(), target_normals ? evaluation.normals() : kNone, buf.nn,
                                   buf.d2, buf.moved.size(), last_distance, threads);
  result.transform = pose;
  result.max_distance = last_distance;
  result.correspondences = eval.matched;
  result.fitness = static_cast<double>(eval.matched) / static_cast<double>(source.size());
  result.inlier_rmse =
      eval.matched > 0 ? std::sqrt(eval.squared_distances / static_cast<double>(eval.matched)) : 0.0;
  result.information = eval.information;
  result.has_plane_information = target_normals;
  result.plane_information = eval.plane_information;
  result.termination = reason;
  result.converged =
      reason == TerminationReason::kTransformationEpsilon || reason == TerminationReason::kFitnessEpsilon;
  result.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return result;
}

}  // namespace

IcpResult align(const PointCloud& source, const PointCloud& target, const KdTree& target_tree,
                const Eigen::Isometry3d& initial_guess, const ResolvedIcpOptions& settings,
                const std::vector<uint8_t>& target_boundary, const CancelToken* cancel) {
  const auto start = std::chrono::steady_clock::now();
  check(settings);
  const ResolvedIcpOptions& s = settings;
  const int threads = s.threads;
  if (source.empty()) fail("align: the source cloud is empty");
  if (target.empty()) fail("align: the target cloud is empty");
  if (target_tree.size() != target.size())
    fail("align: the KD-tree indexes " + std::to_string(target_tree.size()) + " points, the target has " +
         std::to_string(target.size()));
  const bool use_normal_angle = s.options.max_normal_angle_deg > 0 && s.options.max_normal_angle_deg < 180;
  const bool need_source_normals = s.options.metric == Metric::kSymmetric ||
                                   s.options.metric == Metric::kGeneralized ||
                                   s.options.association == Association::kNormalShooting || use_normal_angle;
  const bool need_target_normals = s.options.metric != Metric::kPointToPoint || use_normal_angle;
  if (need_source_normals && !source.has_normals())
    fail(
        "align: the source cloud has no normals (needed by the symmetric and gicp metrics, normal_shooting "
        "and "
        "max_normal_angle_deg)");
  if (need_target_normals && !target.has_normals())
    fail(
        "align: the target cloud has no normals (needed by point_to_plane, symmetric, gicp and "
        "max_normal_angle_deg)");
  if (!target_boundary.empty() && target_boundary.size() != target.size())
    fail("align: " + std::to_string(target_boundary.size()) + " boundary flags for a target of " +
         std::to_string(target.size()) + " points");
  const bool use_boundary = s.options.reject_boundaries && target.has_normals();
  std::vector<uint8_t> computed_boundary;
  if (use_boundary && target_boundary.empty())
    computed_boundary =
        boundary_points(target, target_tree, s.boundary_radius, s.options.boundary_angle_deg, threads);
  const uint8_t* on_boundary =
      use_boundary ? (target_boundary.empty() ? computed_boundary.data() : target_boundary.data()) : nullptr;
  CloudPartners partners(target, target_tree, on_boundary);
  if (s.options.metric == Metric::kNdt) {
    // The loop pairs with the target's distributions; fitness, RMSE and the information matrices
    // are taken against its points, as for every other metric.
    VoxelPartners cells(target, s.ndt_voxel, threads);
    return run_icp(source, cells, partners, target.has_normals(), need_source_normals, use_normal_angle,
                   initial_guess, s, cancel, start);
  }
  if (s.options.association == Association::kProjective) {
    if (!target.projection)
      fail("align: association projective needs the target's sensor projection (a scan with a range grid)");
    ProjectivePartners projective(target, on_boundary, threads);
    return run_icp(source, projective, partners, target.has_normals(), need_source_normals, use_normal_angle,
                   initial_guess, s, cancel, start);
  }
  if (s.options.association == Association::kNormalShooting) {
    ShootingPartners shooting(target, target_tree, on_boundary);
    return run_icp(source, shooting, partners, target.has_normals(), need_source_normals, use_normal_angle,
                   initial_guess, s, cancel, start);
  }
  return run_icp(source, partners, partners, target.has_normals(), need_source_normals, use_normal_angle,
                 initial_guess, s, cancel, start);
}

IcpResult align_to_mesh(const PointCloud& source, const MeshClosestPoints& mesh,
                        const Eigen::Isometry3d& initial_guess, const ResolvedIcpOptions& settings,
                        const CancelToken* cancel) {
  const auto start = std::chrono::steady_clock::now();
  check(settings);
  const ResolvedIcpOptions& s = settings;
  if (source.empty()) fail("align_to_mesh: the source cloud is empty");
  const bool use_normal_angle = s.options.max_normal_angle_deg > 0 && s.options.max_normal_angle_deg < 180;
  const bool need_source_normals =
      s.options.metric == Metric::kSymmetric || s.options.metric == Metric::kGeneralized || use_normal_angle;
  if (need_source_normals && !source.has_normals())
    fail(
        "align_to_mesh: the source cloud has no normals (needed by the symmetric and gicp metrics and "
        "max_normal_angle_deg)");
  if (s.options.metric == Metric::kNdt) fail("align_to_mesh: metric ndt needs a target cloud, not a mesh");
  MeshPartners partners(mesh, s.options.reject_boundaries);
  return run_icp(source, partners, partners, true, need_source_normals, use_normal_angle, initial_guess, s,
                 cancel, start);
}

}  // namespace s2m::icp
