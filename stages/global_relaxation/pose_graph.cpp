// Pose-graph relaxation with Ceres: SE(3) edge residuals whitened by the square root of each
// edge's information matrix, quaternion manifolds, robust loop closures, pruning, components.
#include "stages/global_relaxation/pose_graph.h"

#include <ceres/ceres.h>
#include <ceres/rotation.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <map>
#include <memory>
#include <numeric>

#include "pipeline/core/errors.h"
#include "pipeline/core/math.h"
#include "pipeline/core/robust_stats.h"
#include "pipeline/core/spanning_tree.h"

namespace s2m::relax {
namespace {

using Vector6d = Eigen::Matrix<double, 6, 1>;

constexpr int kMaxCeresThreads = 1;  // see solve_once()

// S with S^T S = information. Eigenvalues below floor_share x the largest are raised to that
// floor, so a weakly constrained pair still gives a positive definite system while contributing
// almost nothing along its unconstrained directions. Edges whose free motions were removed get
// no floor (the floor would pull the scans toward the pair's slide; the priors keep the system
// positive definite instead).
Matrix6d sqrt_information(const Matrix6d& information, double floor_share = 1e-9) {
  const Matrix6d sym = 0.5 * (information + information.transpose());
  const Eigen::SelfAdjointEigenSolver<Matrix6d> eig(sym);
  Vector6d values = eig.eigenvalues();
  const double floor = std::max(values.maxCoeff(), 0.0) * floor_share;
  for (int i = 0; i < 6; ++i) values[i] = std::sqrt(std::max(values[i], floor));
  return values.asDiagonal() * eig.eigenvectors().transpose();
}

// Residual of one edge over the poses (scan -> world) of its two scans, parameterised as an
// Eigen quaternion (x, y, z, w) and a translation each. See edge_error() for the definition.
class EdgeCost {
 public:
  EdgeCost(const Eigen::Isometry3d& measured, const Matrix6d& sqrt_info)
      : q_measured_inv_(Eigen::Quaterniond(measured.rotation()).conjugate()),
        t_measured_(measured.translation()),
        sqrt_info_(sqrt_info) {}

  template <class T>
  bool operator()(const T* q_source, const T* t_source, const T* q_target, const T* t_target, T* out) const {
    using Quat = Eigen::Quaternion<T>;
    using Vec3 = Eigen::Matrix<T, 3, 1>;
    const Eigen::Map<const Quat> qs(q_source);
    const Eigen::Map<const Quat> qt(q_target);
    const Eigen::Map<const Vec3> ts(t_source);
    const Eigen::Map<const Vec3> tt(t_target);
    // Estimated source -> target motion, then its deviation from the measurement.
    const Quat qt_inv = qt.conjugate();
    const Quat q_est = qt_inv * qs;
    const Vec3 t_est = qt_inv * (ts - tt);
    const Quat q_d = q_est * q_measured_inv_.template cast<T>();
    const Vec3 t_d = t_est - q_d * t_measured_.template cast<T>();
    const T wxyz[4] = {q_d.w(), q_d.x(), q_d.y(), q_d.z()};
    T angle_axis[3];
    ceres::QuaternionToAngleAxis(wxyz, angle_axis);
    Eigen::Matrix<T, 6, 1> xi;
    xi << angle_axis[0], angle_axis[1], angle_axis[2], t_d[0], t_d[1], t_d[2];
    Eigen::Map<Eigen::Matrix<T, 6, 1>> residual(out);
    residual = sqrt_info_.template cast<T>() * xi;
    return true;
  }

 private:
  Eigen::Quaterniond q_measured_inv_;
  Eigen::Vector3d t_measured_;
  Matrix6d sqrt_info_;
};

struct NodeState {
  Eigen::Quaterniond q = Eigen::Quaterniond::Identity();  // coefficients (x, y, z, w) are the parameters
  Eigen::Vector3d t = Eigen::Vector3d::Zero();
  Eigen::Isometry3d pose() const {
    Eigen::Isometry3d p = Eigen::Isometry3d::Identity();
    p.linear() = q.normalized().toRotationMatrix();
    p.translation() = t;
    return p;
  }
};

// The maximum-weight spanning tree over `active` (indices into graph.edges), from `root`.
SpanningTree start_tree(const PoseGraph& graph, const std::vector<int>& active, int root) {
  std::vector<PoseEdge> pe;
  pe.reserve(active.size());
  for (int e : active) pe.push_back(graph.edges[e]);  // the spanning-tree part of each edge
  return spanning_tree_poses(static_cast<int>(graph.scans.size()), pe, root);
}

// A prior on one scan: a virtual edge to the fixed scan (whose pose is the identity) measuring
// the scan's start pose, so its error is the scan's world-frame motion away from the start.
struct Prior {
  int node = 0;
  Eigen::Isometry3d start = Eigen::Isometry3d::Identity();
  Matrix6d sqrt_info = Matrix6d::Zero();
};

// Adds the active edges (with the loss) and the priors (plain) to `problem`; marks added nodes.
void build_problem(const PoseGraph& graph, const std::vector<int>& active,
                   const std::vector<Matrix6d>& sqrt_infos, const std::vector<Prior>& priors, int fixed,
                   RobustKernel loss, double scale, std::vector<NodeState>* nodes, std::vector<bool>* added,
                   ceres::Problem* problem) {
  added->assign(nodes->size(), false);
  const auto add_node = [&](int n) {
    if ((*added)[n]) return;
    (*added)[n] = true;
    NodeState& s = (*nodes)[n];
    problem->AddParameterBlock(s.q.coeffs().data(), 4, new ceres::EigenQuaternionManifold);
    problem->AddParameterBlock(s.t.data(), 3);
  };
  for (int e : active) {
    const RelaxEdge& edge = graph.edges[e];
    add_node(edge.source);
    add_node(edge.target);
    ceres::LossFunction* rho = nullptr;
    // Every edge gets the loss, spanning-tree edges too: a heavy false pair lands in the tree (the
    // bunny with a false closure copied from its best pair did), and a plain tree edge then
    // outvotes the robust good edges around it. A bridge keeps zero residual whatever the loss.
    if (scale > 0) {
      switch (loss) {
        case RobustKernel::kHuber:
          rho = new ceres::HuberLoss(scale);
          break;
        case RobustKernel::kTukey:
          rho = new ceres::TukeyLoss(scale);
          break;
        case RobustKernel::kCauchy:
          rho = new ceres::CauchyLoss(scale);
          break;
        case RobustKernel::kNone:
          break;
      }
    }
    auto* cost =
        new ceres::AutoDiffCostFunction<EdgeCost, 6, 4, 3, 4, 3>(new EdgeCost(edge.transform, sqrt_infos[e]));
    NodeState& s = (*nodes)[edge.source];
    NodeState& t = (*nodes)[edge.target];
    problem->AddResidualBlock(cost, rho, s.q.coeffs().data(), s.t.data(), t.q.coeffs().data(), t.t.data());
  }
  for (const Prior& prior : priors) {
    if (!(*added)[prior.node] || !(*added)[fixed]) continue;
    auto* cost =
        new ceres::AutoDiffCostFunction<EdgeCost, 6, 4, 3, 4, 3>(new EdgeCost(prior.start, prior.sqrt_info));
    NodeState& s = (*nodes)[prior.node];
    NodeState& f = (*nodes)[fixed];
    problem->AddResidualBlock(cost, nullptr, s.q.coeffs().data(), s.t.data(), f.q.coeffs().data(),
                              f.t.data());
  }
  if ((*added)[fixed]) {
    problem->SetParameterBlockConstant((*nodes)[fixed].q.coeffs().data());
    problem->SetParameterBlockConstant((*nodes)[fixed].t.data());
  }
}

SolveSummary solve_once(const PoseGraph& graph, const std::vector<int>& active,
                        const std::vector<Matrix6d>& sqrt_infos, const std::vector<Prior>& priors, int fixed,
                        RobustKernel loss, double scale, const RelaxOptions& options, int threads,
                        std::vector<NodeState>* nodes, std::string* linear_solver,
                        std::string* sparse_library) {
  ceres::Problem::Options problem_options;
  problem_options.manifold_ownership = ceres::TAKE_OWNERSHIP;
  ceres::Problem problem(problem_options);
  std::vector<bool> added;
  build_problem(graph, active, sqrt_infos, priors, fixed, loss, scale, nodes, &added, &problem);
  SolveSummary out;
  if (!added[fixed]) return out;  // a single scan: nothing to solve

  ceres::Solver::Options so;
  so.linear_solver_type = ceres::SPARSE_NORMAL_CHOLESKY;
  so.sparse_linear_algebra_library_type = ceres::SUITE_SPARSE;
  // Ceres' multi-threaded evaluator adds the per-thread partial costs and gradients in an order
  // that depends on scheduling: with 2 threads the final cost differed from the 1-thread run in
  // the last bits (measured), and those numbers drive step acceptance and termination. Bit-equal
  // results for any thread count matter more than the gain (none measured on 1,000 scans: 0.35 s
  // with 2 threads, 0.29 s with 1), so the evaluation runs on one thread.
  so.num_threads = std::min(std::max(threads, 1), kMaxCeresThreads);
  so.max_num_iterations = options.max_iterations;
  so.function_tolerance = 1e-12;
  so.gradient_tolerance = 1e-14;
  so.parameter_tolerance = 1e-12;
  so.logging_type = ceres::SILENT;  // library code never prints
  so.minimizer_progress_to_stdout = false;
  std::string why;
  if (!so.IsValid(&why)) throw StageError(kStageName, "Ceres rejects the solver options: " + why);

  ceres::Solver::Summary summary;
  ceres::Solve(so, &problem, &summary);
  if (summary.termination_type == ceres::FAILURE) {
    throw StageError(kStageName, "the pose-graph solve failed: " + summary.message);
  }
  out.initial_cost = summary.initial_cost;
  out.final_cost = summary.final_cost;
  out.iterations = summary.num_successful_steps + summary.num_unsuccessful_steps;
  out.converged = summary.termination_type == ceres::CONVERGENCE;
  out.robust_scale = scale;
  out.message = summary.message;
  out.seconds = summary.total_time_in_seconds;
  *linear_solver = ceres::LinearSolverTypeToString(summary.linear_solver_type_used);
  *sparse_library = ceres::SparseLinearAlgebraLibraryTypeToString(summary.sparse_linear_algebra_library_type);
  return out;
}

// Union-find over scan indices; each group's root is its smallest node.
class DisjointSets {
 public:
  explicit DisjointSets(int count) : parent_(count) { std::iota(parent_.begin(), parent_.end(), 0); }
  int find(int x) {
    while (parent_[x] != x) x = parent_[x] = parent_[parent_[x]];
    return x;
  }
  void join(int a, int b) {
    a = find(a);
    b = find(b);
    if (a != b) parent_[std::max(a, b)] = std::min(a, b);
  }

 private:
  std::vector<int> parent_;
};

// Whether both ends of edge `removed` stay connected through the other active edges.
bool is_connected_without(int node_count, const std::vector<RelaxEdge>& edges, const std::vector<int>& active,
                          int removed) {
  DisjointSets sets(node_count);
  for (int e : active)
    if (e != removed) sets.join(edges[e].source, edges[e].target);
  return sets.find(edges[removed].source) == sets.find(edges[removed].target);
}

Eigen::Matrix3d cross(const Eigen::Vector3d& v) {
  Eigen::Matrix3d m;
  m << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return m;
}

// Ad_X for the (rotation, translation) 6-vector: a small motion in X's frame, seen in the frame X
// maps into.
Matrix6d adjoint(const Eigen::Isometry3d& x) {
  Matrix6d a = Matrix6d::Zero();
  const Eigen::Matrix3d r = x.linear();
  a.topLeftCorner<3, 3>() = r;
  a.bottomRightCorner<3, 3>() = r;
  a.bottomLeftCorner<3, 3>() = cross(x.translation()) * r;
  return a;
}

// Eigenvalue summary of a 3x3 covariance block: sqrt of the largest eigenvalue and its direction.
void largest_std(const Eigen::Matrix3d& block, double* std_out, Eigen::Vector3d* direction) {
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eig(0.5 * (block + block.transpose()));
  *std_out = std::sqrt(std::max(eig.eigenvalues()(2), 0.0));
  Eigen::Vector3d v = eig.eigenvectors().col(2);
  int k = 0;
  v.cwiseAbs().maxCoeff(&k);
  *direction = v(k) < 0 ? Eigen::Vector3d(-v) : v;
}

// "[0.71 0.71 0.00]": rounded to 2 decimals, without "-0.00".
std::string vector_text(const Eigen::Vector3d& v) {
  const auto r = [](double x) { return std::round(x * 100.0) / 100.0 + 0.0; };
  char buf[64];
  std::snprintf(buf, sizeof buf, "[%.2f %.2f %.2f]", r(v.x()), r(v.y()), r(v.z()));
  return buf;
}

// Pose covariances of the relaxed scans at the final poses (ceres::Covariance, SPARSE_QR), and
// which of them the data do not determine.
void pose_uncertainty(const PoseGraph& graph, const std::vector<int>& active,
                      const std::vector<Matrix6d>& sqrt_infos, const std::vector<Prior>& priors, int fixed,
                      RobustKernel loss, double scale, const RelaxOptions& options,
                      const std::vector<bool>& relaxed, std::vector<NodeState> nodes, RelaxResult* result) {
  const int n = static_cast<int>(nodes.size());
  result->uncertainty.assign(n, PoseUncertainty{});
  ceres::Problem::Options problem_options;
  problem_options.manifold_ownership = ceres::TAKE_OWNERSHIP;
  ceres::Problem problem(problem_options);
  std::vector<bool> added;
  build_problem(graph, active, sqrt_infos, priors, fixed, loss, scale, &nodes, &added, &problem);
  std::vector<std::pair<const double*, const double*>> blocks;
  std::vector<int> wanted;
  for (int s = 0; s < n; ++s) {
    if (s == fixed || !relaxed[s] || !added[s]) continue;
    wanted.push_back(s);
    const double* q = nodes[s].q.coeffs().data();
    const double* t = nodes[s].t.data();
    blocks.emplace_back(q, q);
    blocks.emplace_back(q, t);
    blocks.emplace_back(t, t);
  }
  if (wanted.empty()) return;
  ceres::Covariance::Options co;
  co.algorithm_type = ceres::SPARSE_QR;
  co.sparse_linear_algebra_library_type = ceres::SUITE_SPARSE;
  co.num_threads = 1;
  ceres::Covariance covariance(co);
  const bool ok = covariance.Compute(blocks, &problem);
  if (!ok)
    result->covariance_message = "the pose covariance is rank-deficient: the data do not fix every pose";
  // Largest displacement std a constrained scan may show, in scan units.
  const double limit = options.undetermined_std * graph.sigma;
  for (int s : wanted) {
    PoseUncertainty& u = result->uncertainty[s];
    if (!ok) {
      u.determined = false;
      u.why = "(covariance rank-deficient)";
      continue;
    }
    const double* q = nodes[s].q.coeffs().data();
    const double* t = nodes[s].t.data();
    double qq[9], qt[9], tt[9];
    covariance.GetCovarianceBlockInTangentSpace(q, q, qq);
    covariance.GetCovarianceBlockInTangentSpace(q, t, qt);
    covariance.GetCovarianceBlockInTangentSpace(t, t, tt);
    // EigenQuaternionManifold: Plus(q, d) = [cos|d|, sin|d| d/|d|] * q, a rotation by 2|d|, so the
    // rotation vector is 2 d.
    const Eigen::Map<const Eigen::Matrix<double, 3, 3, Eigen::RowMajor>> mqq(qq), mqt(qt), mtt(tt);
    u.covariance.topLeftCorner<3, 3>() = 4.0 * mqq;
    u.covariance.topRightCorner<3, 3>() = 2.0 * mqt;
    u.covariance.bottomLeftCorner<3, 3>() = 2.0 * mqt.transpose();
    u.covariance.bottomRightCorner<3, 3>() = mtt;
    u.computed = true;
    double rot_std = 0;
    largest_std(u.covariance.bottomRightCorner<3, 3>(), &u.translation_std, &u.translation_direction);
    largest_std(u.covariance.topLeftCorner<3, 3>(), &rot_std, &u.rotation_axis);
    u.rotation_std_deg = rot_std * 180.0 / kPi;
    double radius = 0;
    for (int e : active)
      if (graph.edges[e].source == s || graph.edges[e].target == s)
        radius = std::max(radius, graph.edges[e].radius);
    char buf[160];
    // Held by the prior: along the worst direction the data add less than 3x the prior's
    // information (the posterior variance is >= 1/4 of the prior's), i.e. the pairs do not fix it.
    bool prior_t = false, prior_r = false;
    for (const Prior& prior : priors) {
      if (prior.node != s) continue;
      const Matrix6d info = prior.sqrt_info.transpose() * prior.sqrt_info;
      // The prior weighs a fixed-frame motion about the fixed origin, (w, tau); the covariance is
      // of (w, d) with d = tau + w x t: (w, d) = L (w, tau), L = [[I, 0], [-[t]x, I]].
      Matrix6d l = Matrix6d::Identity();
      l.bottomLeftCorner<3, 3>() = -cross(nodes[s].t);
      const Matrix6d prior_cov = l * info.inverse() * l.transpose();
      const Eigen::Vector3d ut = u.translation_direction, ur = u.rotation_axis;
      prior_t = ut.dot(u.covariance.bottomRightCorner<3, 3>() * ut) >=
                0.25 * ut.dot(prior_cov.bottomRightCorner<3, 3>() * ut);
      prior_r = ur.dot(u.covariance.topLeftCorner<3, 3>() * ur) >=
                0.25 * ur.dot(prior_cov.topLeftCorner<3, 3>() * ur);
    }
    if (prior_t || !(u.translation_std <= limit)) {
      std::snprintf(buf, sizeof buf, "along %s (translation std %.3g)",
                    vector_text(u.translation_direction).c_str(), u.translation_std);
      u.why = buf;
    } else if (prior_r || (radius > 0 && !(rot_std * radius <= limit))) {
      std::snprintf(buf, sizeof buf, "about %s (rotation std %.3g deg)", vector_text(u.rotation_axis).c_str(),
                    u.rotation_std_deg);
      u.why = buf;
    }
    u.determined = u.why.empty();
  }
}

}  // namespace

Matrix6d remove_motions(const Matrix6d& information, const std::vector<Vector6d>& motions) {
  if (motions.empty()) return information;
  Eigen::MatrixXd d(6, static_cast<Eigen::Index>(motions.size()));
  for (size_t k = 0; k < motions.size(); ++k) d.col(static_cast<Eigen::Index>(k)) = motions[k];
  const Eigen::MatrixXd id = information * d;
  const Eigen::MatrixXd did = d.transpose() * id;
  // A pseudo-inverse: motions the information already ignores (D^T I D ~ 0) need no removal.
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eig(0.5 * (did + did.transpose()));
  const double top = std::max(eig.eigenvalues().maxCoeff(), 0.0);
  Eigen::VectorXd inv = Eigen::VectorXd::Zero(eig.eigenvalues().size());
  for (Eigen::Index i = 0; i < inv.size(); ++i)
    if (eig.eigenvalues()(i) > 1e-12 * top && eig.eigenvalues()(i) > 0) inv(i) = 1.0 / eig.eigenvalues()(i);
  const Eigen::MatrixXd pinv = eig.eigenvectors() * inv.asDiagonal() * eig.eigenvectors().transpose();
  Matrix6d out = information - id * pinv * id.transpose();
  return 0.5 * (out + out.transpose());
}

PoseGraph graph_from_pairs(const std::vector<PairResult>& pairs, const std::vector<std::string>& scans,
                           const RelaxOptions& options, double resolution) {
  check_options(options);
  if (options.information_sigma.automatic && !(resolution > 0)) {
    throw StageError(kStageName,
                     "information_sigma: 'auto' needs the scan resolution, which is unknown (<= 0)");
  }
  const double sigma = options.information_sigma.resolve(resolution);
  PoseGraph graph;
  graph.scans = scans;
  graph.sigma = sigma;
  std::vector<const PairResult*> used;
  const auto index = [&](const std::string& n) {
    const auto it = std::find(scans.begin(), scans.end(), n);
    return it == scans.end() ? -1 : static_cast<int>(it - scans.begin());
  };
  std::vector<double> inliers, lengths;
  for (const PairResult& p : pairs) {
    if (!p.accepted) continue;
    const int s = index(p.source);
    const int t = index(p.target);
    if (s < 0 || t < 0 || s == t) continue;
    used.push_back(&p);
    inliers.push_back(static_cast<double>(std::max<size_t>(p.inliers, 1)));
    lengths.push_back(p.transform.translation().norm());
    RelaxEdge edge;
    edge.source = s;
    edge.target = t;
    edge.transform = p.transform;
    edge.information = Matrix6d::Zero();
    edge.weight = p.fitness * static_cast<double>(std::max<size_t>(p.inliers, 1));
    graph.edges.push_back(edge);
  }
  const double n_ref = std::max(median(inliers), 1.0);
  const double extent = std::max(median(lengths), sigma);
  for (size_t i = 0; i < used.size(); ++i) {
    const PairResult& p = *used[i];
    Matrix6d info;
    if (p.has_information && p.information.allFinite() && p.information.diagonal().maxCoeff() > 0) {
      info = p.information;
    } else {
      info.setZero();
      info.diagonal() << extent * extent, extent * extent, extent * extent, 1, 1, 1;
      info *= inliers[i];
    }
    RelaxEdge& edge = graph.edges[i];
    edge.reference_information = info / (n_ref * sigma * sigma);
    // A degenerate pair says nothing along its weak motions: take them out of its information.
    if (p.constraint.assessed && p.constraint.degenerate)
      for (const WeakDirection& w : p.constraint.weak)
        if (w.motion.allFinite() && w.motion.norm() > 0) edge.free_motions.push_back(w.motion.normalized());
    edge.information = remove_motions(edge.reference_information, edge.free_motions);
    // The overlap's RMS radius about its centroid, from Open3D's matrix (trace of the rotation
    // block about the centroid = 2 sum |q - c|^2, its translation block N I).
    if (p.has_information && p.information(3, 3) > 0) {
      const double count = p.information(3, 3);
      const Eigen::Matrix3d sum_cross = p.information.topRightCorner<3, 3>();
      const Eigen::Vector3d c = Eigen::Vector3d(sum_cross(2, 1), sum_cross(0, 2), sum_cross(1, 0)) / count;
      // trace(sum |q|^2 I - q q^T) = 2 sum |q|^2; sum |q - c|^2 = sum |q|^2 - N |c|^2.
      const double spread = 0.5 * p.information.topLeftCorner<3, 3>().trace() - count * c.squaredNorm();
      edge.radius = std::sqrt(std::max(spread, 0.0) / count);
      edge.centre = c;
    }
  }
  return graph;
}

Eigen::Matrix<double, 6, 1> edge_error(const RelaxEdge& edge, const Eigen::Isometry3d& source_pose,
                                       const Eigen::Isometry3d& target_pose) {
  const Eigen::Isometry3d estimated = target_pose.inverse() * source_pose;
  const Eigen::Isometry3d d = estimated * edge.transform.inverse();
  const Eigen::AngleAxisd aa(Eigen::Matrix3d(d.rotation()));
  Eigen::Matrix<double, 6, 1> xi;
  xi.head<3>() = aa.angle() * aa.axis();
  xi.tail<3>() = d.translation();
  return xi;
}

double whitened_residual(const RelaxEdge& edge, const Eigen::Isometry3d& source_pose,
                         const Eigen::Isometry3d& target_pose) {
  const Eigen::Matrix<double, 6, 1> xi = edge_error(edge, source_pose, target_pose);
  return (sqrt_information(edge.information, edge.free_motions.empty() ? 1e-9 : 0.0) * xi).norm();
}

std::vector<std::vector<int>> connected_components(int node_count, const std::vector<RelaxEdge>& edges) {
  DisjointSets sets(node_count);
  for (const RelaxEdge& e : edges) {
    if (e.source < 0 || e.target < 0 || e.source >= node_count || e.target >= node_count) continue;
    sets.join(e.source, e.target);
  }
  std::vector<std::vector<int>> groups(node_count);
  for (int n = 0; n < node_count; ++n) groups[sets.find(n)].push_back(n);
  std::vector<std::vector<int>> out;
  for (auto& g : groups)
    if (!g.empty()) out.push_back(std::move(g));
  // Groups are in order of their smallest node; a stable sort keeps that as the tie-break.
  std::stable_sort(out.begin(), out.end(), [](const auto& a, const auto& b) { return a.size() > b.size(); });
  return out;
}

namespace {

// Edges (indices into graph.edges, from `active`) that the cycle check removes, lightest first;
// see RelaxOptions::cycle_tolerance. An edge goes when no triangle through it closes and at
// least one of its triangles runs through two edges that close a triangle elsewhere: it then
// contradicts confirmed pairs, not merely other unconfirmed ones. Every verdict is taken on the
// whole active set, so the outcome does not depend on the edge order.
std::vector<PrunedEdge> cycle_check(const PoseGraph& graph, const std::vector<int>& active,
                                    const RelaxOptions& options) {
  std::vector<PrunedEdge> out;
  if (options.cycle_tolerance <= 0) return out;
  const double max_gap = options.cycle_tolerance * graph.sigma;
  // The measured motion between two scans (a -> b), from a non-degenerate active edge.
  std::map<std::pair<int, int>, int> between;
  for (int e : active) {
    const RelaxEdge& edge = graph.edges[e];
    if (!edge.free_motions.empty()) continue;
    between.emplace(std::make_pair(edge.source, edge.target), e);
    between.emplace(std::make_pair(edge.target, edge.source), e);
  }
  const auto motion = [&](int a, int b, Eigen::Isometry3d* t) {
    const auto it = between.find({a, b});
    if (it == between.end()) return -1;
    const RelaxEdge& edge = graph.edges[it->second];
    *t = edge.source == a ? edge.transform : edge.transform.inverse();
    return it->second;
  };
  struct Verdict {
    bool closes = false;
    std::vector<std::pair<int, int>> open;  // the other two edges of each triangle that does not close
    PrunedEdge best;                        // the best-closing triangle's gaps
  };
  // Each scan's neighbours through those edges, ascending: a triangle's third scan is one of the
  // source's, so the work follows the edges, not edges x scans.
  std::vector<std::vector<int>> neighbours(graph.scans.size());
  for (const auto& [ab, e] : between) neighbours[ab.first].push_back(ab.second);
  std::map<int, Verdict> verdicts;
  for (int e : active) {
    const RelaxEdge& edge = graph.edges[e];
    if (!edge.free_motions.empty()) continue;
    const Eigen::Vector3d at_source = edge.transform.inverse() * edge.centre;
    Verdict v;
    v.best = PrunedEdge{e, std::numeric_limits<double>::infinity(), 0, 0, true};
    for (int k : neighbours[edge.source]) {
      Eigen::Isometry3d to_k, from_k;
      if (k == edge.target) continue;
      const int first = motion(edge.source, k, &to_k);
      const int second = first < 0 ? -1 : motion(k, edge.target, &from_k);
      if (second < 0) continue;
      const Eigen::Isometry3d path = from_k * to_k;
      const double rotation_deg =
          Eigen::AngleAxisd(path.rotation() * edge.transform.rotation().transpose()).angle() * 180.0 / kPi;
      const double gap = (path * at_source - edge.centre).norm();
      if (rotation_deg <= options.cycle_rotation_deg && gap <= max_gap) {
        v.closes = true;
      } else {
        v.open.emplace_back(first, second);
      }
      if (gap / graph.sigma < v.best.residual) v.best = PrunedEdge{e, gap / graph.sigma, rotation_deg, gap, true};
    }
    verdicts.emplace(e, std::move(v));
  }
  const auto confirmed = [&](int e) {
    const auto it = verdicts.find(e);
    return it != verdicts.end() && it->second.closes;
  };
  for (const auto& [e, v] : verdicts) {
    if (v.closes) continue;
    const bool contradicts = std::any_of(v.open.begin(), v.open.end(), [&](const std::pair<int, int>& sides) {
      return confirmed(sides.first) && confirmed(sides.second);
    });
    if (contradicts) out.push_back(v.best);
  }
  std::stable_sort(out.begin(), out.end(), [&](const PrunedEdge& a, const PrunedEdge& b) {
    return graph.edges[a.edge].weight < graph.edges[b.edge].weight;
  });
  return out;
}

}  // namespace

RelaxResult relax(const PoseGraph& graph, const RelaxOptions& options,
                  const std::vector<Eigen::Isometry3d>& initial, int threads) {
  check_options(options);
  const int n = static_cast<int>(graph.scans.size());
  if (n == 0) throw StageError(kStageName, "the pose graph has no scans");
  for (size_t e = 0; e < graph.edges.size(); ++e) {
    const RelaxEdge& edge = graph.edges[e];
    const std::string where = "edge " + std::to_string(e);
    if (edge.source < 0 || edge.source >= n || edge.target < 0 || edge.target >= n ||
        edge.source == edge.target)
      throw StageError(kStageName, where + ": scan indices out of range or equal");
    if (!edge.information.allFinite() || !edge.transform.matrix().allFinite())
      throw StageError(kStageName, where + " (" + graph.scans[edge.source] + " -> " +
                                       graph.scans[edge.target] +
                                       "): transform or information is not finite");
  }
  if (!initial.empty() && static_cast<int>(initial.size()) != n)
    throw StageError(kStageName, "initial poses: " + std::to_string(initial.size()) + " given for " +
                                     std::to_string(n) + " scans");

  RelaxResult result;
  result.poses.assign(n, std::nullopt);
  result.initial_poses.assign(n, std::nullopt);
  result.edge_residuals.assign(graph.edges.size(), -1.0);

  // Which scans are relaxed.
  const std::vector<std::vector<int>> components = connected_components(n, graph.edges);
  int fixed = 0;
  if (!options.fixed_scan.empty()) {
    const auto it = std::find(graph.scans.begin(), graph.scans.end(), options.fixed_scan);
    if (it == graph.scans.end())
      throw StageError(kStageName, "fixed_scan: no scan named '" + options.fixed_scan + "'");
    fixed = static_cast<int>(it - graph.scans.begin());
  }
  std::vector<bool> relaxed(n, true);
  if (components.size() > 1) {
    const auto& main = components.front();
    std::vector<std::string> out_names;
    for (size_t c = 1; c < components.size(); ++c)
      for (int s : components[c]) out_names.push_back(graph.scans[s]);
    std::string list;
    for (const auto& s : out_names) list += (list.empty() ? "" : ", ") + s;
    if (options.on_disconnected == OnDisconnected::kFail) {
      throw StageError(kStageName, "the pair graph falls apart into " + std::to_string(components.size()) +
                                       " pieces; not connected to the largest (" +
                                       std::to_string(main.size()) + " scans): " + list +
                                       " (on_disconnected: largest_component relaxes the "
                                       "largest piece only)");
    }
    relaxed.assign(n, false);
    for (int s : main) relaxed[s] = true;
    for (size_t c = 1; c < components.size(); ++c)
      for (int s : components[c]) result.disconnected.push_back(s);
    std::sort(result.disconnected.begin(), result.disconnected.end());
    if (options.fixed_scan.empty()) {
      fixed = main.front();
    } else if (!relaxed[fixed]) {
      throw StageError(kStageName, "fixed_scan: '" + options.fixed_scan +
                                       "' is not in the largest connected piece of the pair graph");
    }
  }
  result.fixed = fixed;

  std::vector<int> active;
  for (size_t e = 0; e < graph.edges.size(); ++e)
    if (relaxed[graph.edges[e].source]) active.push_back(static_cast<int>(e));

  // Pairs that no triangle of pairs confirms go before the start tree is built (bridges stay).
  for (const PrunedEdge& p : cycle_check(graph, active, options)) {
    if (!is_connected_without(n, graph.edges, active, p.edge)) continue;
    result.pruned.push_back(p);
    active.erase(std::find(active.begin(), active.end(), p.edge));
  }
  const size_t pruned_by_cycles = result.pruned.size();

  // Start poses, in the fixed scan's frame.
  const SpanningTree tree = start_tree(graph, active, fixed);
  std::vector<NodeState> nodes(n);
  for (int s = 0; s < n; ++s) {
    if (!relaxed[s]) continue;
    Eigen::Isometry3d p;
    if (!initial.empty()) {
      p = initial[fixed].inverse() * initial[s];
    } else {
      p = *tree.poses[s];  // the component is connected, so the tree reaches every relaxed scan
    }
    result.initial_poses[s] = p;
    nodes[s].q = Eigen::Quaterniond(p.rotation()).normalized();
    nodes[s].t = p.translation();
  }

  std::vector<Matrix6d> sqrt_infos(graph.edges.size());
  for (int e : active)
    sqrt_infos[e] =
        sqrt_information(graph.edges[e].information, graph.edges[e].free_motions.empty() ? 1e-9 : 0.0);
  const auto residuals_now = [&](std::vector<double>* r) {
    r->assign(graph.edges.size(), -1.0);
    for (int e : active) {
      const RelaxEdge& edge = graph.edges[e];
      const Vector6d xi = edge_error(edge, nodes[edge.source].pose(), nodes[edge.target].pose());
      (*r)[e] = (sqrt_infos[e] * xi).norm();
    }
  };

  // Priors toward the start poses when the pairs leave some motion of some scan free (see relax()
  // in the header): not when the edges without free motions alone join every relaxed scan, as
  // they then fix every pose, and priors toward given poses far off (odometry drifted along a
  // long sequence) could only pull the solution toward the drift.
  std::vector<Prior> priors;
  DisjointSets rigid(n);
  for (int e : active)
    if (graph.edges[e].free_motions.empty()) rigid.join(graph.edges[e].source, graph.edges[e].target);
  bool any_free = false;
  for (int s = 0; s < n; ++s) any_free = any_free || (relaxed[s] && rigid.find(s) != rigid.find(fixed));
  if (any_free) {
    constexpr double kPriorShare = 1e-6;
    std::vector<Matrix6d> prior_info(n, Matrix6d::Zero());
    for (int e : active) {
      const RelaxEdge& edge = graph.edges[e];
      const Matrix6d& ref = edge.reference_information.diagonal().maxCoeff() > 0 ? edge.reference_information
                                                                                 : edge.information;
      // The edge's matrix is in its target's frame; the prior's error is a motion in the fixed frame.
      const Matrix6d back = adjoint(nodes[edge.target].pose()).inverse();
      const Matrix6d world = back.transpose() * ref * back;
      prior_info[edge.source] += kPriorShare * world;
      prior_info[edge.target] += kPriorShare * world;
    }
    for (int s = 0; s < n; ++s) {
      if (!relaxed[s] || s == fixed) continue;
      priors.push_back(Prior{s, nodes[s].pose(), sqrt_information(prior_info[s])});
    }
  }
  result.priors = static_cast<int>(priors.size());

  bool all_converged = true;
  RobustKernel last_loss = RobustKernel::kNone;
  double last_scale = 0;
  const auto run = [&](RobustKernel loss, double scale) {
    last_loss = loss;
    last_scale = scale;
    SolveSummary s = solve_once(graph, active, sqrt_infos, priors, fixed, loss, scale, options, threads,
                                &nodes, &result.linear_solver, &result.sparse_library);
    all_converged = all_converged && (s.converged || s.iterations == 0);
    result.solves.push_back(std::move(s));
  };

  std::vector<double> residuals;
  while (true) {
    if (options.robust_loss == RobustKernel::kNone) {
      run(RobustKernel::kNone, 0);
    } else if (options.robust_scale > 0) {
      run(options.robust_loss, options.robust_scale);
    } else {
      // Auto scale: from a plain solve the first time; after a pruning round, from the residuals
      // the previous robust solve left on the remaining edges (a plain solve each round would
      // cost twice the time for the same scale, the outlier having gone).
      if (result.pruned.size() == pruned_by_cycles) run(RobustKernel::kNone, 0);
      residuals_now(&residuals);
      std::vector<double> values;
      for (int e : active) values.push_back(residuals[e]);
      run(options.robust_loss, std::max(1.0, kMadToSigma * median(values)));
    }
    residuals_now(&residuals);
    if (options.prune_threshold <= 0) break;
    // The worst edge above the threshold whose removal keeps the piece connected (an edge whose
    // removal would cut the graph has nothing to disagree with, so this guard rarely matters).
    std::vector<int> order;
    for (int e : active)
      if (residuals[e] > options.prune_threshold) order.push_back(e);
    std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return residuals[a] > residuals[b]; });
    int worst = -1;
    for (int e : order) {
      if (is_connected_without(n, graph.edges, active, e)) {
        worst = e;
        break;
      }
    }
    if (worst < 0) break;
    const RelaxEdge& edge = graph.edges[worst];
    const Vector6d xi = edge_error(edge, nodes[edge.source].pose(), nodes[edge.target].pose());
    result.pruned.push_back(
        PrunedEdge{worst, residuals[worst], xi.head<3>().norm() * 180.0 / kPi, xi.tail<3>().norm()});
    active.erase(std::find(active.begin(), active.end(), worst));
  }

  for (int s = 0; s < n; ++s)
    if (relaxed[s]) result.poses[s] = nodes[s].pose();
  pose_uncertainty(graph, active, sqrt_infos, priors, fixed, last_loss, last_scale, options, relaxed, nodes,
                   &result);
  result.used_edges = active;
  result.edge_residuals = residuals;
  if (!result.solves.empty()) {
    result.initial_cost = result.solves.front().initial_cost;
    result.final_cost = result.solves.back().final_cost;
    result.message = result.solves.back().message;
  }
  for (const SolveSummary& s : result.solves) {
    result.iterations += s.iterations;
    result.seconds += s.seconds;
  }
  result.converged = all_converged;
  result.threads_used = std::min(std::max(threads, 1), kMaxCeresThreads);
  return result;
}

std::string RelaxResult::brief() const {
  char buf[512];
  std::snprintf(
      buf, sizeof(buf),
      "%zu solve(s), cost %.6g -> %.6g, %d iterations, %.3f s, %s/%s, %zu edge(s) pruned (%zu by cycles), %zu "
      "scan(s) disconnected, %s",
      solves.size(), initial_cost, final_cost, iterations, seconds, linear_solver.c_str(),
      sparse_library.c_str(), pruned.size(),
      static_cast<size_t>(std::count_if(pruned.begin(), pruned.end(), [](const PrunedEdge& p) { return p.by_cycles; })),
      disconnected.size(), converged ? "converged" : "not converged");
  return std::string(buf) + (message.empty() ? "" : ": " + message);
}

}  // namespace s2m::relax
