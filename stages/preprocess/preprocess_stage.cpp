// The preprocess stage: files in, files out, around the algorithms of preprocess.h. Everything it
// writes is a function of the scans and the options (no timings: those go to the metrics).
#include "stages/preprocess/preprocess_stage.h"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <optional>
#include <set>

#include "config/schema.h"
#include "config/yaml_util.h"
#include "pipeline/core/coordinate_offset.h"
#include "pipeline/core/errors.h"
#include "pipeline/core/files.h"
#include "pipeline/core/kdtree.h"
#include "pipeline/core/overlap.h"
#include "pipeline/core/parallel.h"
#include "pipeline/core/scan_io.h"
#include "stages/preprocess/preprocess.h"

namespace s2m::preprocess {

namespace {

constexpr const char* kName = "preprocess";

// "362,272": counts a user reads at a glance.
std::string thousands(size_t n) {
  std::string digits = std::to_string(n);
  std::string out;
  for (size_t i = 0; i < digits.size(); ++i) {
    if (i > 0 && (digits.size() - i) % 3 == 0) out += ',';
    out += digits[i];
  }
  return out;
}

// The message of a StageError without its "preprocess: " prefix, to re-throw it naming the file.
std::string bare_message(const StageError& e) {
  const std::string prefix = e.stage() + ": ";
  const std::string what = e.what();
  return what.rfind(prefix, 0) == 0 ? what.substr(prefix.size()) : what;
}

// "0.000534": three significant digits are what a reader compares.
std::string short_number(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3g", v);
  return buf;
}

double median_of(std::vector<double> values) {
  std::sort(values.begin(), values.end());
  const size_t m = values.size() / 2;
  return values.size() % 2 == 1 ? values[m] : 0.5 * (values[m - 1] + values[m]);
}

class PreprocessStage : public Stage {
 public:
  const std::string& name() const override {
    static const std::string n = kName;
    return n;
  }
  const SectionSchema& schema() const override { return preprocess_schema(); }

  void check(const Project& project, IssueList* issues) const override {
    const YAML::Node section = project.stage_section(kName);
    const PreprocessOptions options = preprocess_schema().decode_or_throw(section, project.file);
    add_check_issue(section, std::string("stages.") + kName, [&] { check_options(options); }, issues);
  }

  std::vector<std::string> inputs(const Project& project, const Workspace&) const override {
    std::vector<std::string> out;
    for (const auto& scan : project.scans) out.push_back(scan.path);
    return out;
  }

  std::vector<std::string> outputs(const Project& project, const Workspace& ws) const override {
    return preprocess_outputs(project, ws);
  }

  void run(StageContext& context) const override;
};

void PreprocessStage::run(StageContext& context) const {
  const auto start = std::chrono::steady_clock::now();
  const Project& project = *context.project;
  const Workspace& ws = *context.workspace;
  const int threads = std::max(1, context.threads);
  auto checkpoint = [&] {
    if (context.cancel) context.cancel->check();
  };
  PreprocessOptions options = preprocess_schema().decode_or_throw(project.stage_section(kName), project.file);
  check_options(options);
  const size_t n = project.scans.size();
  if (n == 0) throw StageError(kName, "the project has no scans");
  // Every scan is read in the local frame (file coordinates - offset); the crop box, given in the
  // file frame, moves with it.
  const Eigen::Vector3d offset = resolve_coordinate_offset(project);
  if (options.crop_box.enabled) {
    options.crop_box.min -= offset;
    options.crop_box.max -= offset;
  }

  // Read every scan (in parallel over files) and measure its resolution on its valid points.
  std::vector<PointCloud> clouds(n);
  std::vector<double> resolutions(n, 0.0);
  ProgressCounter reading(context.progress, kName, "reading scans", n);
  // The first failure in scan order, whatever the scheduling.
  std::vector<size_t> usable(n, 0);  // valid points in range
  parallel_each(n, threads, context.cancel, [&](size_t i) {
    clouds[i] = read_point_cloud(project.scans[i].path, offset);
    // The resolution of what the range limits and the crop box keep (preprocess_scan applies them
    // again: no-op).
    // A copy only when something would be dropped: a scan of tens of millions of points is
    // large enough without a second one.
    const bool limited =
        options.min_range.value > 0 || options.max_range.value > 0 || options.crop_box.enabled;
    std::optional<PointCloud> limited_copy;
    if (limited) {
      limited_copy.emplace(clouds[i]);
      drop_out_of_range(*limited_copy, options.min_range.value, options.max_range.value);
      drop_outside_box(*limited_copy, options.crop_box);
    }
    const PointCloud& kept = limited ? *limited_copy : clouds[i];
    usable[i] = static_cast<size_t>(
        std::count_if(kept.points.begin(), kept.points.end(), [](const Eigen::Vector3f& p) { return is_valid_point(p); }));
    resolutions[i] = scan_resolution(kept, 1);
    reading.add();
  });
  std::vector<std::string> skipped(n);  // why a scan is left out, "" when it is used
  for (size_t i = 0; i < n; ++i) {
    if (usable[i] >= static_cast<size_t>(options.min_points)) continue;
    const std::string why = usable[i] == 0 ? std::string("no valid point in range")
                                           : "only " + std::to_string(usable[i]) +
                                                 " valid points in range, fewer than min_points " +
                                                 std::to_string(options.min_points);
    if (!options.skip_small_scans) {
      throw StageError(kName, project.scans[i].path + ": scan '" + project.scans[i].name + "' has " + why +
                                  ": too few to register; remove it from the project, lower min_points, "
                                  "or set small_scans: skip");
    }
    skipped[i] = why;
    resolutions[i] = 0;  // left out of the project's statistics
  }
  if (std::all_of(skipped.begin(), skipped.end(), [](const std::string& s) { return !s.empty(); })) {
    throw StageError(kName, "every scan is below min_points " + std::to_string(options.min_points));
  }
  // The same scan listed twice (a copied file, two names) would register to itself perfectly.
  std::vector<std::string> duplicates;
  for (size_t i = 0; i < n; ++i) {
    for (size_t j = 0; j < i; ++j) {
      const auto& a = clouds[i].points;
      const auto& b = clouds[j].points;
      if (a.size() == b.size() && std::equal(a.begin(), a.end(), b.begin())) {
        duplicates.push_back(project.scans[j].name + " and " + project.scans[i].name);
        break;
      }
    }
  }
  std::vector<double> measured;
  for (double r : resolutions)
    if (r > 0) measured.push_back(r);
  if (measured.empty()) {
    throw StageError(kName, "cannot measure the scan resolution: no scan has two distinct points");
  }
  // One resolution for the project, so an `auto` length means the same in every scan: the
  // sampling's, unless the scans' noise is coarser (see working_resolution).
  const double spacing = median_of(measured);
  // The first pass takes the raw clouds over; the pass at the noise's scale, when the noise turns
  // out to exceed the sampling, reads the scans again rather than keeping a raw copy of each
  // through the first (reading is a small share of the stage; memory at tens of millions of
  // points is not).
  std::vector<PreprocessResult> results(n);
  auto preprocess_all = [&](double resolution, const char* what, bool again) {
    ProgressCounter processing(context.progress, kName, what, n);
    for (size_t i = 0; i < n; ++i) {
      checkpoint();
      if (!skipped[i].empty()) {  // written empty, so every later stage sees one file per scan
        results[i] = PreprocessResult();
        results[i].summary.points_in = clouds[i].size();
        processing.add();
        continue;
      }
      try {
        results[i] = PreprocessResult();  // the earlier pass's result goes before the new one is made
        PointCloud raw = again ? read_point_cloud(project.scans[i].path, offset) : std::move(clouds[i]);
        clouds[i] = PointCloud();
        results[i] =
            preprocess_scan(std::move(raw), options, resolution, threads, context.cancel, resolutions[i]);
      } catch (const StageError& e) {
        throw StageError(kName, project.scans[i].path + ": " + bare_message(e));
      }
      processing.add();
    }
  };
  preprocess_all(spacing, "scans", false);
  std::vector<double> noise(n, 0.0);
  parallel_each(n, threads, context.cancel, [&](size_t i) {
    const PointCloud& c = results[i].cloud;
    if (skipped[i].empty()) noise[i] = self_plane_noise(c, KdTree(c.points), c.points, 1);
  });
  std::vector<double> noisy;
  for (double v : noise)
    if (v > 0) noisy.push_back(v);
  const double project_noise = noisy.empty() ? 0.0 : median_of(noisy);
  const double resolution = working_resolution(spacing, project_noise);
  if (resolution > spacing) preprocess_all(resolution, "scans at the noise's scale", true);
  clouds.clear();

  YAML::Emitter summary;
  summary << YAML::BeginMap;
  summary << YAML::Key << "resolution" << YAML::Value << format_number(resolution);
  summary << YAML::Key << "spacing" << YAML::Value << format_number(spacing);
  summary << YAML::Key << "noise" << YAML::Value << format_number(project_noise);
  summary << YAML::Key << "units" << YAML::Value << project.units;
  if (project.coordinate_offset.given) {
    summary << YAML::Key << "coordinate_offset" << YAML::Value << YAML::Flow << YAML::BeginSeq
            << format_number(offset.x()) << format_number(offset.y()) << format_number(offset.z())
            << YAML::EndSeq;
  }
  summary << YAML::Key << "scans" << YAML::Value << YAML::BeginSeq;

  YAML::Node scan_metrics;
  size_t total_in = 0, total_out = 0, total_invalid = 0, total_outliers = 0, total_turned = 0,
         total_range = 0, total_cropped = 0;
  for (size_t i = 0; i < n; ++i) {
    checkpoint();
    const ScanEntry& scan = project.scans[i];
    PreprocessResult result = std::move(results[i]);
    results[i] = PreprocessResult();  // release early
    const PreprocessSummary& s = result.summary;
    const std::string file_name = scan.name + ".ply";
    write_point_cloud(ws.file(kName, file_name), result.cloud);

    summary << YAML::BeginMap;
    summary << YAML::Key << "name" << YAML::Value << scan.name;
    summary << YAML::Key << "file" << YAML::Value << file_name;
    summary << YAML::Key << "source" << YAML::Value << std::filesystem::path(scan.path).filename().string();
    summary << YAML::Key << "points_in" << YAML::Value << s.points_in;
    summary << YAML::Key << "invalid" << YAML::Value << s.invalid;
    summary << YAML::Key << "out_of_range" << YAML::Value << s.out_of_range;
    // Only with a crop box: summaries of projects without one stay as they were.
    if (options.crop_box.enabled) summary << YAML::Key << "cropped" << YAML::Value << s.cropped;
    summary << YAML::Key << "outliers" << YAML::Value << s.outliers;
    summary << YAML::Key << "no_normal" << YAML::Value << s.no_normal;
    summary << YAML::Key << "points_out" << YAML::Value << s.points_out;
    summary << YAML::Key << "resolution" << YAML::Value << format_number(s.resolution);
    summary << YAML::Key << "noise" << YAML::Value << format_number(noise[i]);
    summary << YAML::Key << "voxel_size" << YAML::Value << format_number(s.voxel_size);
    summary << YAML::Key << "orientation" << YAML::Value << s.orientation;
    summary << YAML::Key << "turned_by_grid" << YAML::Value << s.normals.flipped_by_reference;
    if (!skipped[i].empty()) summary << YAML::Key << "skipped" << YAML::Value << skipped[i];
    summary << YAML::EndMap;

    YAML::Node m;
    m["points_in"] = s.points_in;
    m["invalid"] = s.invalid;
    m["out_of_range"] = s.out_of_range;
    m["cropped"] = s.cropped;
    m["outliers"] = s.outliers;
    m["no_normal"] = s.no_normal;
    m["points_out"] = s.points_out;
    m["resolution"] = s.resolution;
    m["noise"] = noise[i];
    m["orientation"] = s.orientation;
    m["grid_normals"] = s.grid.with_normal;
    m["grid_long_triangles"] = s.grid.long_triangles;
    m["turned_by_grid"] = s.normals.flipped_by_reference;
    m["seconds"] = s.seconds;
    scan_metrics[scan.name] = m;

    total_in += s.points_in;
    total_out += s.points_out;
    total_invalid += s.invalid;
    total_range += s.out_of_range;
    total_cropped += s.cropped;
    total_outliers += s.outliers;
    total_turned += s.normals.flipped_by_reference;
  }
  summary << YAML::EndSeq << YAML::EndMap;
  atomic_write_text(preprocess_summary_path(ws), std::string(summary.c_str()) + "\n");

  const double seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  context.metrics["scans"] = static_cast<unsigned long long>(n);
  context.metrics["resolution"] = resolution;
  context.metrics["spacing"] = spacing;
  context.metrics["noise"] = project_noise;
  context.metrics["points_in"] = total_in;
  context.metrics["points_out"] = total_out;
  context.metrics["invalid"] = total_invalid;
  context.metrics["out_of_range"] = total_range;
  context.metrics["cropped"] = total_cropped;
  context.metrics["outliers"] = total_outliers;
  context.metrics["seconds"] = seconds;
  context.metrics["per_scan"] = scan_metrics;
  if (project.coordinate_offset.given) {
    for (int k = 0; k < 3; ++k) context.metrics["coordinate_offset"].push_back(offset[k]);
  }
  context.summary.push_back(std::to_string(n) + " scans, " + thousands(total_in) + " -> " +
                            thousands(total_out) + " points, resolution " + short_number(resolution) + " " +
                            project.units + " (spacing " + short_number(spacing) + ", noise " +
                            short_number(project_noise) + ")");
  for (size_t i = 0; i < n; ++i) {
    if (!skipped[i].empty())
      context.summary.push_back("warning: skipped scan " + project.scans[i].name + " (" + skipped[i] +
                                "): it takes no part in the registration or the mesh");
  }
  for (const auto& d : duplicates)
    context.summary.push_back("warning: scans " + d + " hold the same points (one file under two names?)");
  context.summary.push_back(
      thousands(total_invalid) + " invalid, " +
      (total_range > 0 ? thousands(total_range) + " out of range, " : std::string()) +
      (total_cropped > 0 ? thousands(total_cropped) + " outside the crop box, " : std::string()) +
      thousands(total_outliers) + " outliers dropped; " + thousands(total_turned) +
      " normals oriented by the grid against the view direction");
}

}  // namespace

std::unique_ptr<Stage> make_preprocess_stage() { return std::make_unique<PreprocessStage>(); }

std::string preprocessed_cloud_path(const Workspace& ws, const std::string& scan) {
  return ws.file(kName, scan + ".ply");
}

std::string preprocess_summary_path(const Workspace& ws) { return ws.file(kName, "summary.yaml"); }

Project without_skipped_scans(const Project& project, const Workspace& ws) {
  const std::string path = preprocess_summary_path(ws);
  std::set<std::string> skipped;
  try {
    const YAML::Node root = YAML::LoadFile(path);
    for (const auto& scan : root["scans"]) {
      if (scan["skipped"]) skipped.insert(scan["name"].as<std::string>());
    }
  } catch (const YAML::Exception& e) {
    throw IoError(path, "unreadable preprocess summary: " + e.msg);
  }
  if (skipped.empty()) return project;
  Project used = project;
  used.scans.clear();
  for (const auto& s : project.scans)
    if (!skipped.count(s.name)) used.scans.push_back(s);
  return used;
}

std::vector<std::string> preprocess_outputs(const Project& project, const Workspace& ws) {
  std::vector<std::string> out;
  for (const auto& scan : project.scans) out.push_back(preprocessed_cloud_path(ws, scan.name));
  out.push_back(preprocess_summary_path(ws));
  return out;
}

std::vector<PointCloud> read_preprocessed_clouds(const Project& project, const Workspace& ws) {
  std::vector<PointCloud> clouds;
  clouds.reserve(project.scans.size());
  for (const auto& scan : project.scans) clouds.push_back(read_point_cloud(preprocessed_cloud_path(ws, scan.name)));
  return clouds;
}

Eigen::Vector3d resolve_coordinate_offset(const Project& project) {
  const CoordinateOffset& o = project.coordinate_offset;
  if (!o.automatic) return o.value;
  if (project.scans.empty()) return Eigen::Vector3d::Zero();
  return auto_coordinate_offset(read_point_cloud(project.scans.front().path));
}

Eigen::Vector3d read_preprocess_offset(const Workspace& ws) {
  const std::string path = preprocess_summary_path(ws);
  // No summary, no offset: export works from the surface outputs alone, as it always has.
  if (!file_exists(path)) return Eigen::Vector3d::Zero();
  try {
    const YAML::Node offset = YAML::LoadFile(path)["coordinate_offset"];
    if (!offset) return Eigen::Vector3d::Zero();
    if (!offset.IsSequence() || offset.size() != 3)
      throw IoError(path, "'coordinate_offset' is not 3 numbers");
    return Eigen::Vector3d(offset[0].as<double>(), offset[1].as<double>(), offset[2].as<double>());
  } catch (const YAML::Exception& e) {
    throw IoError(path, "unreadable preprocess summary: " + e.msg);
  }
}

namespace {

double read_summary_length(const Workspace& ws, const char* key) {
  const std::string path = preprocess_summary_path(ws);
  double value = 0;
  try {
    const YAML::Node root = YAML::LoadFile(path);
    value = root[key].as<double>(0.0);
  } catch (const YAML::Exception& e) {
    throw IoError(path, "unreadable preprocess summary: " + e.msg);
  }
  if (!(value > 0)) throw IoError(path, std::string("no positive '") + key + "' in the preprocess summary");
  return value;
}

}  // namespace

double read_preprocess_resolution(const Workspace& ws) { return read_summary_length(ws, "resolution"); }

double read_preprocess_spacing(const Workspace& ws) { return read_summary_length(ws, "spacing"); }

}  // namespace s2m::preprocess
