// Registration acceptance measure on the real Stanford bunny: the ten scans registered in memory
// from their own frames, checked against bun.conf, once as they are and once with every scan moved
// by a random rigid motion. By default every option is at its default and the scans are in
// bun.conf's order; with --project the options of the project's preprocess, initial_alignment and
// pairwise_icp sections, its seed and its scan order (sorted file names, as its glob gives) are
// used, so the run is the one `scan2mesh run PROJECT --until pairwise_icp` makes. Also prints the
// time of each stage and, per pair, the error of ICP started at the bun.conf pose (what the data
// and the ground truth allow; an INFO line says whether the run sits there). Prints a table and a verdict per
// criterion; exits 1 when one fails.
// A measurement tool (minutes of work), not a unit test:
//   build/tools/acceptance/bunny_registration [DATASETS_DIR] [--project FILE.yaml]

#include <yaml-cpp/yaml.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <map>
#include <random>

#include "config/schema.h"
#include "pipeline/core/conf.h"
#include "pipeline/core/kdtree.h"
#include "pipeline/core/math.h"
#include "pipeline/core/scan_io.h"
#include "pipeline/core/spanning_tree.h"
#include "stages/initial_alignment/initial_alignment_stage.h"
#include "stages/pairwise_icp/pairwise_icp_stage.h"
#include "stages/preprocess/preprocess.h"

namespace fs = std::filesystem;

namespace s2m {
namespace {

struct Bunny {
  std::vector<std::string> names;
  std::vector<PointCloud> raw;           // as read
  std::vector<Eigen::Isometry3d> truth;  // scan -> world, bun.conf
};

// The options and seed of the registration stages (defaults, or a project's sections).
struct Config {
  preprocess::PreprocessOptions preprocess;
  align::AlignOptions align;
  icp::IcpOptions icp;
  uint64_t seed = 1;
  bool sorted_scans = false;  // the project's glob order instead of bun.conf's
};

std::string g_dir;
Config g_config;

Config project_config(const std::string& file) {
  const YAML::Node root = YAML::LoadFile(file);
  Config c;
  c.sorted_scans = true;
  if (root["seed"]) c.seed = root["seed"].as<uint64_t>();
  const YAML::Node stages = root["stages"];
  const auto section = [&](const char* name) { return stages ? stages[name] : YAML::Node(); };
  c.preprocess = preprocess::preprocess_schema().decode_or_throw(section("preprocess"), file);
  c.align = align::align_schema().decode_or_throw(section("initial_alignment"), file);
  c.icp = icp::icp_schema().decode_or_throw(section("pairwise_icp"), file);
  return c;
}

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

const Bunny& bunny() {
  static const Bunny b = [] {
    Bunny out;
    const std::string& dir = g_dir;
    const ConfFile conf = read_conf(dir + "/bun.conf");
    std::vector<ConfEntry> entries = conf.entries;
    if (g_config.sorted_scans)
      std::sort(entries.begin(), entries.end(),
                [](const ConfEntry& a, const ConfEntry& b) { return a.file < b.file; });
    for (const ConfEntry& e : entries) {
      out.names.push_back(fs::path(e.file).stem().string());
      out.raw.push_back(read_point_cloud(dir + "/" + e.file));
      out.truth.push_back(e.pose);
    }
    return out;
  }();
  return b;
}

struct Registration {
  double resolution = 0;
  std::vector<PointCloud> clouds;  // preprocessed
  std::vector<PairResult> pairs;   // refined
  double preprocess_seconds = 0, align_seconds = 0, icp_seconds = 0;
};

// The pipeline of the registration stages, in memory. `motions` moves each raw scan first.
Registration register_bunny(const std::vector<Eigen::Isometry3d>& motions) {
  const Bunny& b = bunny();
  Registration r;
  std::vector<PointCloud> moved = b.raw;
  std::vector<double> resolutions;
  for (size_t i = 0; i < moved.size(); ++i) {
    const Eigen::Isometry3f m = motions[i].cast<float>();
    for (auto& p : moved[i].points) p = m * p;
    if (moved[i].sensor.view_direction)
      moved[i].sensor.view_direction = motions[i].linear() * *moved[i].sensor.view_direction;
    resolutions.push_back(preprocess::scan_resolution(moved[i], 2));
  }
  // The median as the preprocess stage takes it (the mean of the two middle values for an even
  // count): the upper middle value alone, 0.549 instead of 0.534 mm on the bunny, moved every `auto`
  // length by 3 % and flipped marginal pairs between this tool and `scan2mesh run`.
  std::sort(resolutions.begin(), resolutions.end());
  const size_t m = resolutions.size();
  r.resolution = m % 2 ? resolutions[m / 2] : 0.5 * (resolutions[m / 2 - 1] + resolutions[m / 2]);
  const preprocess::PreprocessOptions& pre = g_config.preprocess;
  auto t0 = std::chrono::steady_clock::now();
  for (size_t i = 0; i < moved.size(); ++i) {
    preprocess::PreprocessOptions o = pre;
    // The scanner looks along +z of the scan's own frame; a moved scan carries that direction along.
    o.view_direction = motions[i].linear() * pre.view_direction;
    r.clouds.push_back(preprocess::preprocess_scan(moved[i], o, r.resolution, 2, nullptr).cloud);
  }
  r.preprocess_seconds = seconds_since(t0);
  t0 = std::chrono::steady_clock::now();
  const align::PairSetAlignment initial =
      align_all_pairs(r.clouds, b.names, {}, g_config.align, r.resolution, g_config.seed, 2);
  r.align_seconds = seconds_since(t0);
  t0 = std::chrono::steady_clock::now();
  r.pairs = refine_pairs(r.clouds, b.names, initial.pairs, g_config.icp, r.resolution, 2).pairs;
  r.icp_seconds = seconds_since(t0);
  return r;
}

struct PairError {
  double overlap = 0;
  double rotation_deg = 0;
  double translation = 0;
  double truth_start_rotation_deg = 0;  // ICP (the stage's settings) started at the bun.conf pose
  double truth_start_translation = 0;
  // Between our estimate and that ICP-from-truth pose: how far the run is from what the data allow.
  double to_truth_start_rotation_deg = 0;
  double to_truth_start_translation = 0;
};

// Errors of each pair in the original scan frames, and its true overlap.
std::map<std::string, PairError> pair_errors(const Registration& r,
                                             const std::vector<Eigen::Isometry3d>& motions) {
  const Bunny& b = bunny();
  std::map<std::string, PairError> out;
  for (const PairResult& p : r.pairs) {
    const size_t s = std::find(b.names.begin(), b.names.end(), p.source) - b.names.begin();
    const size_t t = std::find(b.names.begin(), b.names.end(), p.target) - b.names.begin();
    // Estimated transform between the original frames, and the true one.
    const Eigen::Isometry3d estimate = motions[t].inverse() * p.transform * motions[s];
    const Eigen::Isometry3d truth = b.truth[t].inverse() * b.truth[s];
    PairError e;
    e.rotation_deg = rotation_angle_deg((truth.inverse() * estimate).linear());
    e.translation = (estimate.translation() - truth.translation()).norm();
    // True overlap: share of source points within 2 x resolution of the target under the truth.
    const Eigen::Isometry3f into_target = (motions[t] * truth * motions[s].inverse()).cast<float>();
    std::vector<Eigen::Vector3f> q;
    for (const auto& x : r.clouds[s].points) q.push_back(into_target * x);
    KdTree tree(r.clouds[t].points);
    std::vector<int> idx;
    std::vector<float> d2;
    tree.knn(q.data(), q.size(), 1, &idx, &d2, 2);
    const double limit = 4 * r.resolution * r.resolution;
    e.overlap =
        static_cast<double>(std::count_if(d2.begin(), d2.end(), [&](float d) { return d <= limit; })) /
        q.size();
    // The data limit: ICP started at the ground truth, in the frames the run saw.
    const icp::ResolvedIcpOptions settings = icp::resolve(g_config.icp, r.resolution, 2);
    const icp::IcpResult from_truth =
        icp::align(r.clouds[s], r.clouds[t], tree, motions[t] * truth * motions[s].inverse(), settings);
    const Eigen::Isometry3d refined = motions[t].inverse() * from_truth.transform * motions[s];
    e.truth_start_rotation_deg = rotation_angle_deg((truth.inverse() * refined).linear());
    e.truth_start_translation = (refined.translation() - truth.translation()).norm();
    e.to_truth_start_rotation_deg = rotation_angle_deg((refined.inverse() * estimate).linear());
    e.to_truth_start_translation = (estimate.translation() - refined.translation()).norm();
    out[p.source + "->" + p.target] = e;
  }
  return out;
}

bool verdict(const char* what, bool ok) {
  std::printf("%s  %s\n", ok ? "PASS" : "FAIL", what);
  return ok;
}

int run() {
  const size_t n = bunny().names.size();
  const std::vector<Eigen::Isometry3d> identity(n, Eigen::Isometry3d::Identity());
  std::vector<Eigen::Isometry3d> motions;
  std::mt19937_64 rng(11);
  std::uniform_real_distribution<double> u(-1, 1);
  for (size_t i = 0; i < n; ++i) {
    const Eigen::Vector3d axis = Eigen::Vector3d(u(rng), u(rng), u(rng)).normalized();
    motions.push_back(Eigen::Translation3d(0.1 * u(rng), 0.1 * u(rng), 0.1 * u(rng)) *
                      Eigen::AngleAxisd(M_PI * u(rng), axis));
  }
  const Registration a = register_bunny(identity);
  const Registration b = register_bunny(motions);
  const auto ea = pair_errors(a, identity);
  const auto eb = pair_errors(b, motions);

  bool found = true, accurate = true, none_wrong = true, same_decisions = true, same_errors = true;
  bool at_data_limit = true;
  double worst_to_truth_start_deg = 0, worst_to_truth_start = 0;
  size_t overlapping = 0;
  std::printf(
      "resolution %.6g; stage seconds (2 threads): preprocess %.1f, initial_alignment %.1f, pairwise_icp "
      "%.1f; moved: %.1f, %.1f, %.1f\n",
      a.resolution, a.preprocess_seconds, a.align_seconds, a.icp_seconds, b.preprocess_seconds,
      b.align_seconds, b.icp_seconds);
  std::printf("%-18s %8s %9s %10s %9s | %9s %10s | %12s %10s | %s\n", "pair", "overlap", "accepted",
              "rot deg", "trans mm", "moved acc", "moved rot", "gt-start rot", "gt-st mm", "reason");
  for (size_t i = 0; i < a.pairs.size(); ++i) {
    const PairResult& p = a.pairs[i];
    const std::string key = p.source + "->" + p.target;
    const PairError& e = ea.at(key);
    const PairError& m = eb.at(key);
    std::printf("%-18s %7.1f%% %9s %10.4f %9.3f | %9s %10.4f | %12.4f %10.3f | %s\n", key.c_str(),
                100 * e.overlap, p.accepted ? "yes" : "no", e.rotation_deg, 1000 * e.translation,
                b.pairs[i].accepted ? "yes" : "no", m.rotation_deg, e.truth_start_rotation_deg,
                1000 * e.truth_start_translation, p.reason.c_str());
    if (p.accepted && e.rotation_deg > 1.0) none_wrong = false;
    if (e.overlap >= 0.30) {
      ++overlapping;
      if (!p.accepted) found = false;
      if (p.accepted && (e.rotation_deg > 0.2 || e.translation > 0.0003)) accurate = false;
      if (p.accepted) {
        worst_to_truth_start_deg = std::max(worst_to_truth_start_deg, e.to_truth_start_rotation_deg);
        worst_to_truth_start = std::max(worst_to_truth_start, e.to_truth_start_translation);
        if (e.to_truth_start_rotation_deg > 0.02 || e.to_truth_start_translation > 0.1 * a.resolution)
          at_data_limit = false;
      }
    }
    if (p.accepted != b.pairs[i].accepted) same_decisions = false;
    if (p.accepted && b.pairs[i].accepted && std::abs(e.rotation_deg - m.rotation_deg) > 0.02)
      same_errors = false;
  }
  std::printf("%zu pairs overlap >= 30 %% (share of source points within 2 x resolution under bun.conf)\n",
              overlapping);
  bool ok = verdict("every pair overlapping >= 30 % is accepted", found);
  ok = verdict("those pairs are within 0.2 deg and 0.3 mm of bun.conf", accurate) && ok;
  ok = verdict("no accepted pair is off by more than 1 deg", none_wrong) && ok;
  ok = verdict("moving the scans changes no decision", same_decisions) && ok;
  ok = verdict("moving the scans changes no error by more than 0.02 deg", same_errors) && ok;
  // Not one of the acceptance criteria: where criterion 3's accuracy fails, whether the scans allow
  // better (ICP started at bun.conf lands elsewhere) or not (it lands on our pose).
  std::printf("%s  the >= 30 %% pairs are within 0.02 deg and 0.1 x resolution of ICP started at bun.conf "
              "(worst %.4f deg, %.4f mm); informational\n",
              at_data_limit ? "INFO yes" : "INFO no ", worst_to_truth_start_deg, 1000 * worst_to_truth_start);
  return ok ? 0 : 1;
}

}  // namespace
}  // namespace s2m

int main(int argc, char** argv) {
  std::string datasets, project;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    if (arg == "--project" && i + 1 < argc) {
      project = argv[++i];
    } else if (datasets.empty() && arg.rfind("--", 0) != 0) {
      datasets = arg;
    } else {
      std::fprintf(stderr, "usage: bunny_registration [DATASETS_DIR] [--project FILE.yaml]\n");
      return 2;
    }
  }
  s2m::g_dir = !datasets.empty() ? datasets + "/stanford-bunny" : "../shared/datasets/stanford-bunny";
  if (const char* env = std::getenv("SCAN2MESH_DATA"); env && datasets.empty())
    s2m::g_dir = std::string(env) + "/stanford-bunny";
  try {
    if (!project.empty()) s2m::g_config = s2m::project_config(project);
    return s2m::run();
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bunny_registration: %s\n", e.what());
    return 2;
  }
}
