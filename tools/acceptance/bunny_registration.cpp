// Issue 3's acceptance measure on the real Stanford bunny: the ten scans registered in memory
// from their own frames with every option at its default, checked against bun.conf, once as they
// are and once with every scan moved by a random rigid motion. Prints a table and a verdict per
// criterion; exits 1 when one fails. A measurement tool (minutes of work), not a unit test:
//   build/tools/acceptance/bunny_registration [DATASETS_DIR]

#include <cstdio>
#include <filesystem>
#include <map>
#include <random>

#include "pipeline/core/conf.h"
#include "pipeline/core/kdtree.h"
#include "pipeline/core/pose_graph.h"
#include "pipeline/core/scan_io.h"
#include "stages/initial_alignment/initial_alignment_stage.h"
#include "stages/pairwise_icp/pairwise_icp_stage.h"
#include "stages/preprocess/preprocess.h"

namespace fs = std::filesystem;

namespace s2m {
namespace {

struct Bunny {
  std::vector<std::string> names;
  std::vector<PointCloud> raw;        // as read
  std::vector<Eigen::Isometry3d> truth;  // scan -> world, bun.conf
};

std::string g_dir;

const Bunny& bunny() {
  static const Bunny b = [] {
    Bunny out;
    const std::string& dir = g_dir;
    const ConfFile conf = read_conf(dir + "/bun.conf");
    for (const ConfEntry& e : conf.entries) {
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
    if (moved[i].sensor.view_direction) moved[i].sensor.view_direction = motions[i].linear() * *moved[i].sensor.view_direction;
    resolutions.push_back(scan_resolution(moved[i], 2));
  }
  std::nth_element(resolutions.begin(), resolutions.begin() + resolutions.size() / 2, resolutions.end());
  r.resolution = resolutions[resolutions.size() / 2];
  PreprocessOptions pre;
  for (size_t i = 0; i < moved.size(); ++i) {
    PreprocessOptions o = pre;
    // The scanner looks along +z of the scan's own frame; a moved scan carries that direction along.
    o.view_direction = motions[i].linear() * pre.view_direction;
    r.clouds.push_back(preprocess_scan(moved[i], o, r.resolution, 2, nullptr).cloud);
  }
  const PairSetAlignment initial = align_all_pairs(r.clouds, b.names, {}, AlignOptions{}, r.resolution, 1, 2);
  r.pairs = refine_pairs(r.clouds, b.names, initial.pairs, icp::IcpOptions{}, r.resolution, 2).pairs;
  return r;
}

struct PairError {
  double overlap = 0;
  double rotation_deg = 0;
  double translation = 0;
};

// Errors of each pair in the original scan frames, and its true overlap.
std::map<std::string, PairError> pair_errors(const Registration& r, const std::vector<Eigen::Isometry3d>& motions) {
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
    e.overlap = static_cast<double>(std::count_if(d2.begin(), d2.end(), [&](float d) { return d <= limit; })) / q.size();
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
  size_t overlapping = 0;
  std::printf("%-18s %8s %9s %10s %9s | %9s %10s\n", "pair", "overlap", "accepted", "rot deg", "trans mm",
              "moved acc", "moved rot");
  for (size_t i = 0; i < a.pairs.size(); ++i) {
    const PairResult& p = a.pairs[i];
    const std::string key = p.source + "->" + p.target;
    const PairError& e = ea.at(key);
    const PairError& m = eb.at(key);
    std::printf("%-18s %7.1f%% %9s %10.4f %9.3f | %9s %10.4f\n", key.c_str(), 100 * e.overlap,
                p.accepted ? "yes" : "no", e.rotation_deg, 1000 * e.translation, b.pairs[i].accepted ? "yes" : "no",
                m.rotation_deg);
    if (p.accepted && e.rotation_deg > 1.0) none_wrong = false;
    if (e.overlap >= 0.30) {
      ++overlapping;
      if (!p.accepted) found = false;
      if (p.accepted && (e.rotation_deg > 0.2 || e.translation > 0.0003)) accurate = false;
    }
    if (p.accepted != b.pairs[i].accepted) same_decisions = false;
    if (p.accepted && b.pairs[i].accepted && std::abs(e.rotation_deg - m.rotation_deg) > 0.02) same_errors = false;
  }
  std::printf("%zu pairs overlap >= 30 %% (share of source points within 2 x resolution under bun.conf)\n",
              overlapping);
  bool ok = verdict("every pair overlapping >= 30 % is accepted", found);
  ok = verdict("those pairs are within 0.2 deg and 0.3 mm of bun.conf", accurate) && ok;
  ok = verdict("no accepted pair is off by more than 1 deg", none_wrong) && ok;
  ok = verdict("moving the scans changes no decision", same_decisions) && ok;
  ok = verdict("moving the scans changes no error by more than 0.02 deg", same_errors) && ok;
  return ok ? 0 : 1;
}

}  // namespace
}  // namespace s2m

int main(int argc, char** argv) {
  s2m::g_dir = argc > 1 ? std::string(argv[1]) + "/stanford-bunny" : "../shared/datasets/stanford-bunny";
  if (const char* env = std::getenv("SCAN2MESH_DATA"); env && argc < 2) s2m::g_dir = std::string(env) + "/stanford-bunny";
  try {
    return s2m::run();
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bunny_registration: %s\n", e.what());
    return 2;
  }
}
