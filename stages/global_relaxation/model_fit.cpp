// The registered scans fitted to a model mesh: placement, ICP to the model's triangles, deviations.
#include "stages/global_relaxation/model_fit.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "pipeline/core/errors.h"
#include "pipeline/core/mesh_closest.h"
#include "pipeline/core/mesh_metrics.h"
#include "stages/initial_alignment/initial_alignment.h"
#include "stages/pairwise_icp/icp.h"

namespace s2m::relax {

namespace {

constexpr const char* kStage = "global_relaxation";
// The merged scans are fitted with at most this many points, spread evenly over the scans.
constexpr size_t kFitPoints = 40000;
// The model is sampled with this many points per resolution-sized cell of its area for the
// coarse placement (FPFH needs a density like the scans').
constexpr double kSamplesPerCell = 1.0;
// From the coarse placement, ICP reaches this many resolutions and narrows to the default.
constexpr double kFitReach = 10.0;

struct Posed {
  const PointCloud* cloud;
  Eigen::Isometry3d pose;  // scan -> the frame the sample is in
};

// Every k-th point of the posed clouds (normals rotated), k such that at most `limit` are kept.
PointCloud merged_sample(const std::vector<Posed>& posed, size_t limit) {
  size_t total = 0;
  for (const Posed& p : posed) total += p.cloud->size();
  const size_t stride = std::max<size_t>(1, (total + limit - 1) / std::max<size_t>(1, limit));
  PointCloud out;
  size_t k = 0;
  for (const Posed& p : posed) {
    const PointCloud& c = *p.cloud;
    const Eigen::Isometry3f t = p.pose.cast<float>();
    for (size_t j = 0; j < c.size(); ++j, ++k) {
      if (k % stride != 0 || !c.has_normals()) continue;
      out.points.push_back(t * c.points[j]);
      out.normals.push_back(t.linear() * c.normals[j]);
    }
  }
  return out;
}

// Samples of the model's surface with their faces' normals, about kSamplesPerCell per
// resolution^2 of its area.
PointCloud model_sample(const TriangleMesh& model, const MeshClosestPoints& closest, double resolution,
                        uint64_t seed) {
  double area = 0;
  for (const auto& f : model.faces)
    area += 0.5 * (model.vertices[f[1]] - model.vertices[f[0]])
                      .cross(model.vertices[f[2]] - model.vertices[f[0]])
                      .norm();
  const size_t count = std::clamp<size_t>(
      static_cast<size_t>(kSamplesPerCell * area / (resolution * resolution)), 1000, 2000000);
  PointCloud out;
  for (const auto& p : sample_mesh_surface(model, count, seed)) out.points.push_back(p.cast<float>());
  std::vector<Eigen::Vector3f> on;
  std::vector<float> d2;
  closest.closest(out.points.data(), out.points.size(), &on, &out.normals, &d2, nullptr);
  return out;
}

// The model fits: point-to-plane (the model's faces are the exact surface), reaching kFitReach
// resolutions from the start and narrowing to the default.
icp::IcpOptions fit_options() {
  icp::IcpOptions o;
  o.metric = icp::Metric::kPointToPlane;
  o.max_iterations = 100;
  o.max_correspondence_distance = Length::Auto(kFitReach);
  o.correspondence_distance_decay = 0.85;
  return o;
}

// How far the cloud under `pose` lies from the model, over all its points.
ScanDeviation deviation(const PointCloud& cloud, const Eigen::Isometry3d& pose,
                        const MeshClosestPoints& closest, int threads) {
  const Eigen::Isometry3f t = pose.cast<float>();
  std::vector<Eigen::Vector3f> moved(cloud.size());
  for (size_t j = 0; j < moved.size(); ++j) moved[j] = t * cloud.points[j];
  std::vector<Eigen::Vector3f> on, normals;
  std::vector<float> d2;
  closest.closest(moved.data(), moved.size(), &on, &normals, &d2, nullptr, threads);
  std::vector<double> distance(moved.size());
  double sum2 = 0, signed_sum = 0;
  for (size_t j = 0; j < moved.size(); ++j) {
    distance[j] = std::sqrt(static_cast<double>(d2[j]));
    sum2 += d2[j];
    signed_sum += normals[j].dot(moved[j] - on[j]);
  }
  const DistanceStats s = distance_stats(distance);
  ScanDeviation d;
  d.points = moved.size();
  d.mean_signed = signed_sum / static_cast<double>(moved.size());
  d.median = s.median;
  d.p95 = s.p95;
  d.max = s.max;
  d.rms = std::sqrt(sum2 / static_cast<double>(moved.size()));
  return d;
}

}  // namespace

std::string ModelFit::brief() const {
  double worst = 0;
  std::string worst_scan;
  for (const auto& s : scans)
    if (s.median >= worst) worst = s.median, worst_scan = s.scan;
  size_t alone = 0, refined = 0;
  for (const auto& s : scans) {
    alone += s.placed == "alone" ? 1 : 0;
    refined += s.placed == "refined" ? 1 : 0;
  }
  char buf[384];
  std::snprintf(
      buf, sizeof buf,
      "fitted to the model (start: %s): %d ICP iterations, fitness %.3f, rmse %.3g; median deviation "
      "largest for %s (%.3g)%s%s%s",
      start.c_str(), icp_iterations, fitness, rmse, worst_scan.c_str(), worst,
      refined ? ("; " + std::to_string(refined) + " scan(s) refined alone").c_str() : "",
      alone ? ("; " + std::to_string(alone) + " unposed scan(s) placed alone").c_str() : "",
      unplaced.empty() ? "" : ("; " + std::to_string(unplaced.size()) + " not placed").c_str());
  return buf;
}

ModelFit fit_to_model(const std::vector<PointCloud>& clouds, const std::vector<std::string>& names,
                      const std::vector<std::optional<Eigen::Isometry3d>>& poses, const TriangleMesh& model,
                      const std::optional<Eigen::Isometry3d>& given, double resolution, uint64_t seed,
                      int threads, bool per_scan, const CancelToken* cancel) {
  if (!(resolution > 0)) throw StageError(kStage, "model: the resolution is not positive");
  const MeshClosestPoints closest(model);
  std::vector<Posed> registered;
  for (size_t i = 0; i < clouds.size(); ++i)
    if (poses[i]) registered.push_back({&clouds[i], *poses[i]});
  const PointCloud merged = merged_sample(registered, kFitPoints);
  if (merged.empty()) throw StageError(kStage, "model: no registered scan has points with normals to fit");
  std::optional<PointCloud> samples;  // of the model, for feature placements
  const auto model_samples = [&]() -> const PointCloud& {
    if (!samples) samples = model_sample(model, closest, resolution, seed);
    return *samples;
  };
  align::AlignOptions features;
  features.method = align::AlignMethod::kFpfh;
  const icp::ResolvedIcpOptions icp_settings = icp::resolve(fit_options(), resolution, threads);

  ModelFit fit;
  if (given) {
    fit.transform = *given;
    fit.start = "given poses";
  } else {
    const align::PairAlignment coarse =
        align::align_pair(merged, model_samples(), features, resolution, seed, threads);
    if (!coarse.accepted)
      throw StageError(kStage, "model: the registered scans could not be placed on the model by features (" +
                                   coarse.reason + "); give the scans' poses in the model's frame");
    fit.transform = coarse.transform;
    fit.start = "features";
    fit.coarse_overlap = coarse.overlap;
  }
  if (cancel) cancel->check();
  const icp::IcpResult r = icp::align_to_mesh(merged, closest, fit.transform, icp_settings, cancel);
  fit.transform = r.transform;
  fit.icp_iterations = r.iterations;
  fit.fitness = r.fitness;
  fit.rmse = r.inlier_rmse;

  fit.poses.resize(clouds.size());
  for (size_t i = 0; i < clouds.size(); ++i) {
    if (poses[i]) fit.poses[i] = fit.transform * *poses[i];
    // A scan without points with normals has nothing to fit or measure (it keeps the set's pose).
    if (clouds[i].empty() || !clouds[i].has_normals()) continue;
    if (cancel) cancel->check();
    std::string placed = "set";
    double fitness = r.fitness;
    Eigen::Isometry3d pose = Eigen::Isometry3d::Identity();
    if (poses[i]) {
      pose = *fit.poses[i];
    } else {
      const align::PairAlignment coarse =
          align::align_pair(clouds[i], model_samples(), features, resolution, seed, threads);
      if (!coarse.accepted) {
        fit.unplaced.emplace_back(names[i], coarse.reason);
        continue;
      }
      pose = coarse.transform;
      placed = "alone";
    }
    if (placed == "alone" || per_scan) {
      const icp::IcpResult own =
          icp::align_to_mesh(merged_sample({{&clouds[i], Eigen::Isometry3d::Identity()}}, kFitPoints),
                             closest, pose, icp_settings, cancel);
      pose = own.transform;
      fitness = own.fitness;
      fit.icp_iterations += own.iterations;
      if (placed == "set") placed = "refined";
    }
    fit.poses[i] = pose;
    ScanDeviation d = deviation(clouds[i], pose, closest, threads);
    d.scan = names[i];
    d.placed = placed;
    d.fitness = fitness;
    fit.scans.push_back(d);
  }
  return fit;
}

}  // namespace s2m::relax
