// Google Benchmark microbenchmarks of the pipeline's hot kernels (KD-tree, normals, FPFH, one ICP
// iteration per metric, pose-graph solve, Poisson surface), one thread, on fixed seeded inputs.
// Usage: scan2mesh-microbench [--benchmark_filter=...] [--benchmark_min_time=0.2]
#include <benchmark/benchmark.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <memory>
#include <random>
#include <string>
#include <vector>

#include "pipeline/core/conf.h"
#include "pipeline/core/kdtree.h"
#include "pipeline/core/point_cloud.h"
#include "pipeline/core/scan_io.h"
#include "stages/global_relaxation/pose_graph.h"
#include "stages/initial_alignment/fpfh.h"
#include "stages/initial_alignment/keypoints.h"
#include "stages/initial_alignment/matching.h"
#include "stages/pairwise_icp/icp.h"
#include "stages/preprocess/preprocess.h"
#include "stages/surface/poisson.h"
#include "tests/test_support.h"

namespace {

// Every kernel runs on one thread: the per-item times compare with the single-thread target figures.
constexpr int kThreads = 1;

// The bunny pair bun045 -> bun000, raw and preprocessed with the default options, loaded once.
struct BunnyPair {
  s2m::PointCloud raw_target;  // bun000 as read, invalid points dropped
  s2m::PointCloud raw_source;  // bun045 likewise
  s2m::PointCloud target;      // preprocessed (defaults)
  s2m::PointCloud source;
  Eigen::Isometry3d start = Eigen::Isometry3d::Identity();  // bun045 -> bun000 from bun.conf
  double resolution = 0;                                    // bun000's raw median spacing
};

Eigen::Isometry3d conf_pose(const s2m::ConfFile& conf, const std::string& stem) {
  for (const auto& e : conf.entries)
    if (std::filesystem::path(e.file).stem().string() == stem) return e.pose;
  throw std::runtime_error("no pose for " + stem + " in bun.conf");
}

// nullptr when the dataset is absent (the benchmarks then report an error and skip).
const BunnyPair* bunny_pair() {
  static const std::unique_ptr<BunnyPair> pair = []() -> std::unique_ptr<BunnyPair> {
    const std::string dir = s2m::test::bunny_dir();
    if (dir.empty() || !std::filesystem::exists(dir + "/bun000.ply") ||
        !std::filesystem::exists(dir + "/bun045.ply") || !std::filesystem::exists(dir + "/bun.conf"))
      return nullptr;
    auto p = std::make_unique<BunnyPair>();
    p->raw_target = s2m::read_point_cloud(dir + "/bun000.ply");
    p->raw_source = s2m::read_point_cloud(dir + "/bun045.ply");
    s2m::preprocess::drop_invalid(p->raw_target);
    s2m::preprocess::drop_invalid(p->raw_source);
    p->resolution = s2m::preprocess::scan_resolution(p->raw_target, kThreads);
    const s2m::preprocess::PreprocessOptions defaults;
    p->target = s2m::preprocess::preprocess_scan(p->raw_target, defaults, p->resolution, kThreads).cloud;
    p->source = s2m::preprocess::preprocess_scan(p->raw_source, defaults, p->resolution, kThreads).cloud;
    const s2m::ConfFile conf = s2m::read_conf(dir + "/bun.conf");
    p->start = conf_pose(conf, "bun000").inverse() * conf_pose(conf, "bun045");
    return p;
  }();
  return pair.get();
}

#define REQUIRE_BUNNY(state, name)                                                        \
  const BunnyPair* name = bunny_pair();                                                   \
  if (!name) {                                                                            \
    state.SkipWithError("bunny scans not found ($SCAN2MESH_DATA or ../shared/datasets)"); \
    return;                                                                               \
  }

// Raw bun045 points moved into bun000's frame: the queries of a registration.
std::vector<Eigen::Vector3f> moved_source(const BunnyPair& b, const std::vector<Eigen::Vector3f>& points) {
  std::vector<Eigen::Vector3f> out(points.size());
  const Eigen::Isometry3f t = b.start.cast<float>();
  for (size_t i = 0; i < points.size(); ++i) out[i] = t * points[i];
  return out;
}

// ---- KD-tree -------------------------------------------------------------------------------------

void BM_KdTreeBuild(benchmark::State& state) {
  REQUIRE_BUNNY(state, b);
  for (auto _ : state) {
    s2m::KdTree tree(b->raw_target.points);
    benchmark::DoNotOptimize(tree.size());
  }
  state.SetItemsProcessed(state.iterations() * b->raw_target.size());
  state.counters["points"] = static_cast<double>(b->raw_target.size());
}
BENCHMARK(BM_KdTreeBuild)->Unit(benchmark::kMillisecond);

// Arg: k. Items = queries, so items_per_second gives the per-query time.
void BM_KdTreeKnn(benchmark::State& state) {
  REQUIRE_BUNNY(state, b);
  const int k = static_cast<int>(state.range(0));
  const s2m::KdTree tree(b->raw_target.points);
  const std::vector<Eigen::Vector3f> queries = moved_source(*b, b->raw_source.points);
  std::vector<int> indices;
  std::vector<float> d2;
  for (auto _ : state) {
    tree.knn(queries.data(), queries.size(), k, &indices, &d2, kThreads);
    benchmark::DoNotOptimize(indices.data());
  }
  state.SetItemsProcessed(state.iterations() * queries.size());
  // Seconds per query (printed with an SI prefix: "300n" = 300 ns).
  state.counters["per_query"] =
      benchmark::Counter(static_cast<double>(queries.size()),
                         benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
}
BENCHMARK(BM_KdTreeKnn)->Arg(1)->Arg(20)->Unit(benchmark::kMillisecond);

// ---- normals and FPFH ----------------------------------------------------------------------------

// PCA normals of the raw bun000 scan with the preprocess defaults' neighbourhood (20 nearest within
// 8 x resolution), oriented toward the view direction (no reference normals).
void BM_EstimateNormals(benchmark::State& state) {
  REQUIRE_BUNNY(state, b);
  s2m::preprocess::NormalOptions o;
  o.neighbors = 20;
  o.radius = 8.0 * b->resolution;
  o.min_neighbors = 6;
  o.use_reference = false;
  s2m::PointCloud input = b->raw_target;
  input.normals.clear();
  for (auto _ : state) {
    state.PauseTiming();
    s2m::PointCloud cloud = input;
    state.ResumeTiming();
    const s2m::preprocess::NormalResult r = s2m::preprocess::estimate_normals(cloud, o, kThreads);
    benchmark::DoNotOptimize(r.estimated);
  }
  state.SetItemsProcessed(state.iterations() * input.size());
}
BENCHMARK(BM_EstimateNormals)->Unit(benchmark::kMillisecond);

// FPFH of the preprocessed bun000's keypoints over the keypoints, as initial_alignment computes
// them with its defaults (keypoint voxel 2 x resolution, feature radius 10 x resolution, 8
// neighbours at least).
std::vector<Eigen::Vector3f> pick(const std::vector<Eigen::Vector3f>& v, const std::vector<int>& indices) {
  std::vector<Eigen::Vector3f> out;
  for (int i : indices) out.push_back(v[i]);
  return out;
}

void BM_Fpfh(benchmark::State& state) {
  REQUIRE_BUNNY(state, b);
  const std::vector<int> keys = s2m::align::intrinsic_voxel_keypoints(b->target.points, 2.0 * b->resolution);
  const std::vector<Eigen::Vector3f> points = pick(b->target.points, keys);
  const std::vector<Eigen::Vector3f> normals = pick(b->target.normals, keys);
  std::vector<int> all(keys.size());
  for (size_t i = 0; i < all.size(); ++i) all[i] = static_cast<int>(i);
  for (auto _ : state) {
    const auto d = s2m::align::compute_fpfh(points, normals, all, 10.0 * b->resolution, kThreads, 8);
    benchmark::DoNotOptimize(d.data());
  }
  state.SetItemsProcessed(state.iterations() * keys.size());
  state.counters["keypoints"] = static_cast<double>(keys.size());
}
BENCHMARK(BM_Fpfh)->Unit(benchmark::kMillisecond);

// Mutual nearest-neighbour matching of the FPFH descriptors of the preprocessed pair bun045 ->
// bun000, with the initial_alignment defaults (exact search, mutual filter). Items = source
// descriptors.
void BM_MatchFeatures(benchmark::State& state) {
  REQUIRE_BUNNY(state, b);
  const auto descriptors = [&](const s2m::PointCloud& cloud) {
    const std::vector<int> keys = s2m::align::intrinsic_voxel_keypoints(cloud.points, 2.0 * b->resolution);
    std::vector<int> all(keys.size());
    for (size_t i = 0; i < all.size(); ++i) all[i] = static_cast<int>(i);
    std::vector<s2m::align::FpfhDescriptor> d = s2m::align::compute_fpfh(
        pick(cloud.points, keys), pick(cloud.normals, keys), all, 10.0 * b->resolution, kThreads, 8);
    d.erase(std::remove_if(d.begin(), d.end(), [](const auto& x) { return !s2m::align::fpfh_valid(x); }),
            d.end());
    return d;
  };
  const auto source = descriptors(b->source);
  const auto target = descriptors(b->target);
  for (auto _ : state) {
    const auto m = s2m::align::match_features(source, target, s2m::align::MatchOptions{}, kThreads);
    benchmark::DoNotOptimize(m.data());
    state.counters["matches"] = static_cast<double>(m.size());
  }
  state.SetItemsProcessed(state.iterations() * source.size());
  state.counters["descriptors"] = static_cast<double>(source.size());
}
BENCHMARK(BM_MatchFeatures)->Unit(benchmark::kMillisecond);

// ---- ICP -----------------------------------------------------------------------------------------

// One align() call with max_iterations 1 on the preprocessed pair from the .conf pose, the default
// options otherwise. The target's KD-tree and boundary flags are built once outside the loop (the
// stage reuses them across pairs); the call still includes its final fitness evaluation (one more
// 1-NN pass), so compare with BM_IcpPairKnn1 x 2.
void BM_IcpIteration(benchmark::State& state) {
  REQUIRE_BUNNY(state, b);
  s2m::icp::IcpOptions o;
  o.metric = static_cast<s2m::icp::Metric>(state.range(0));
  o.max_iterations = 1;
  const s2m::icp::ResolvedIcpOptions s = s2m::icp::resolve(o, b->resolution, kThreads);
  const s2m::KdTree tree(b->target.points);
  const std::vector<uint8_t> boundary =
      s2m::icp::boundary_points(b->target, tree, s.boundary_radius, s.options.boundary_angle_deg, kThreads);
  for (auto _ : state) {
    const s2m::icp::IcpResult r = s2m::icp::align(b->source, b->target, tree, b->start, s, boundary);
    benchmark::DoNotOptimize(r.transform);
  }
  state.SetItemsProcessed(state.iterations() * b->source.size());
  state.SetLabel(o.metric == s2m::icp::Metric::kPointToPoint   ? "point_to_point"
                 : o.metric == s2m::icp::Metric::kPointToPlane ? "point_to_plane"
                                                               : "symmetric");
}
BENCHMARK(BM_IcpIteration)
    ->Arg(static_cast<int>(s2m::icp::Metric::kPointToPoint))
    ->Arg(static_cast<int>(s2m::icp::Metric::kPointToPlane))
    ->Arg(static_cast<int>(s2m::icp::Metric::kSymmetric))
    ->Unit(benchmark::kMillisecond);

// The raw 1-NN queries of the same source points on the same target tree: the yardstick of the
// "one ICP iteration <= 1.2 x raw queries" target.
void BM_IcpPairKnn1(benchmark::State& state) {
  REQUIRE_BUNNY(state, b);
  const s2m::KdTree tree(b->target.points);
  const std::vector<Eigen::Vector3f> queries = moved_source(*b, b->source.points);
  std::vector<int> indices;
  std::vector<float> d2;
  for (auto _ : state) {
    tree.knn(queries.data(), queries.size(), 1, &indices, &d2, kThreads);
    benchmark::DoNotOptimize(indices.data());
  }
  state.SetItemsProcessed(state.iterations() * queries.size());
  state.counters["per_query"] =
      benchmark::Counter(static_cast<double>(queries.size()),
                         benchmark::Counter::kIsIterationInvariantRate | benchmark::Counter::kInvert);
}
BENCHMARK(BM_IcpPairKnn1)->Unit(benchmark::kMillisecond);

// ---- pose graph ----------------------------------------------------------------------------------

// A ring of n scans 5 cm apart (as tools/bench_pose_graph makes): odometry edges to the next scan,
// n/5 closures to a scan 2-9 steps ahead and one closing the ring, each measured with small
// seeded noise, information diag(1e4 rad^-2, 1e6 m^-2).
s2m::relax::PoseGraph ring_graph(int n) {
  std::mt19937 rng(42 + n);
  std::normal_distribution<double> g(0.0, 1.0);
  const double radius = 0.05 * n / (2 * M_PI);
  std::vector<Eigen::Isometry3d> truth(n);
  for (int i = 0; i < n; ++i) {
    const double a = 2 * M_PI * i / n;
    truth[i] = Eigen::Translation3d(radius * std::cos(a), radius * std::sin(a), 0) *
               Eigen::AngleAxisd(a, Eigen::Vector3d::UnitZ());
  }
  s2m::relax::PoseGraph graph;
  for (int i = 0; i < n; ++i) graph.scans.push_back("scan" + std::to_string(i));
  s2m::Matrix6d info = s2m::Matrix6d::Identity();
  info.topLeftCorner<3, 3>() *= 1e4;
  info.bottomRightCorner<3, 3>() *= 1e6;
  const auto add = [&](int s, int t, double weight) {
    const Eigen::Vector3d w(g(rng), g(rng), g(rng));
    const Eigen::Isometry3d noise = Eigen::Translation3d(2e-4 * Eigen::Vector3d(g(rng), g(rng), g(rng))) *
                                    Eigen::AngleAxisd(0.1 * M_PI / 180 * w.norm(), w.normalized());
    s2m::relax::RelaxEdge e;
    e.source = s;
    e.target = t;
    e.transform = noise * truth[t].inverse() * truth[s];
    e.information = info;
    e.weight = weight;
    graph.edges.push_back(e);
  };
  for (int i = 0; i + 1 < n; ++i) add(i, i + 1, 1.0);
  std::uniform_int_distribution<int> pick(0, n - 1);
  for (int k = 0; k < n / 5; ++k) {
    const int a = pick(rng);
    const int b = a + 2 + pick(rng) % 8;
    if (b < n) add(a, b, 0.5);
  }
  add(n - 1, 0, 0.5);
  return graph;
}

void BM_PoseGraphRelax(benchmark::State& state) {
  const s2m::relax::PoseGraph graph = ring_graph(static_cast<int>(state.range(0)));
  const s2m::relax::RelaxOptions options;
  for (auto _ : state) {
    const s2m::relax::RelaxResult r = s2m::relax::relax(graph, options, {}, kThreads);
    benchmark::DoNotOptimize(r.iterations);
  }
  state.counters["edges"] = static_cast<double>(graph.edges.size());
}
BENCHMARK(BM_PoseGraphRelax)->Arg(100)->Arg(1000)->Unit(benchmark::kMillisecond);

// ---- surface -------------------------------------------------------------------------------------

// Poisson (CGAL solve + our marching tetrahedra) of 20,000 points on a unit sphere (Fibonacci
// lattice, seeded radial noise of 0.1 %, exact normals), point spacing about 0.025. Arg: grid
// spacing in thousandths (50 = 2 x spacing, 25 = 1 x spacing).
void BM_PoissonSphere(benchmark::State& state) {
  constexpr int kPoints = 20000;
  std::mt19937 rng(7);
  std::normal_distribution<double> noise(0.0, 1e-3);
  std::vector<Eigen::Vector3f> points(kPoints), normals(kPoints);
  const double golden = M_PI * (3.0 - std::sqrt(5.0));
  for (int i = 0; i < kPoints; ++i) {
    const double z = 1.0 - (2.0 * i + 1.0) / kPoints;
    const double r = std::sqrt(1.0 - z * z);
    const Eigen::Vector3d n(r * std::cos(golden * i), r * std::sin(golden * i), z);
    normals[i] = n.cast<float>();
    points[i] = ((1.0 + noise(rng)) * n).cast<float>();
  }
  s2m::surface::PoissonOptions o;
  o.grid_spacing = state.range(0) * 1e-3;
  size_t faces = 0;
  for (auto _ : state) {
    const s2m::surface::PoissonResult r = s2m::surface::poisson_reconstruct(points, normals, o, kThreads);
    faces = r.mesh.faces.size();
    benchmark::DoNotOptimize(faces);
  }
  state.counters["faces"] = static_cast<double>(faces);
}
BENCHMARK(BM_PoissonSphere)->Arg(50)->Arg(25)->Unit(benchmark::kMillisecond);

}  // namespace

BENCHMARK_MAIN();
