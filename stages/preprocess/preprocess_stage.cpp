// The preprocess stage: files in, files out, around the algorithms of preprocess.h. Everything it
// writes is a function of the scans and the options (no timings: those go to the metrics).
#include "stages/preprocess/preprocess_stage.h"

#include <yaml-cpp/yaml.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <memory>
#include <optional>
#include <set>

#include "config/schema.h"
#include "config/yaml_util.h"
#include "pipeline/core/coordinate_offset.h"
#include "pipeline/core/errors.h"
#include "pipeline/core/files.h"
#include "pipeline/core/kdtree.h"
#include "pipeline/core/overlap.h"
#include "pipeline/core/pairs.h"
#include "pipeline/core/parallel.h"
#include "pipeline/core/readable.h"
#include "pipeline/core/scan_io.h"
#include "scan2mesh/version.h"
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

double median_of(std::vector<double> values) {
  std::sort(values.begin(), values.end());
  const size_t m = values.size() / 2;
  return values.size() % 2 == 1 ? values[m] : 0.5 * (values[m - 1] + values[m]);
}

// The stage's files per scan besides its cloud (docs/formats.md): what the survey measured of the
// raw scan, and the scan's record (its summary entry with the keys it was made from). The
// pass at the spacing, kept for the jobs' next step only, goes under at_spacing/.
std::string survey_path(const Workspace& ws, const std::string& scan) {
  return ws.file(kName, "survey/" + scan + ".yaml");
}
std::string record_path(const Workspace& ws, const std::string& scan) {
  return ws.file(kName, "scans/" + scan + ".yaml");
}
std::string first_cloud_path(const Workspace& ws, const std::string& scan) {
  return ws.file(kName, "at_spacing/" + scan + ".ply");
}
std::string first_record_path(const Workspace& ws, const std::string& scan) {
  return ws.file(kName, "at_spacing/" + scan + ".yaml");
}

// What the gather jobs write for the jobs per scan (docs/scale-out.md): the spacing before the
// pass at it, then also the resolution.
constexpr const char* kSpacingFile = "gathered/spacing.yaml";
constexpr const char* kResolutionFile = "gathered/resolution.yaml";

YAML::Node load_yaml(const std::string& path) {
  if (!file_exists(path)) throw IoError(path, "missing: run the step that writes it first");
  try {
    return YAML::LoadFile(path);
  } catch (const YAML::Exception& e) {
    throw IoError(path, "invalid YAML: " + e.msg, e.mark.is_null() ? 0 : e.mark.line + 1);
  }
}

double read_gathered(const std::string& path, const char* key) {
  const YAML::Node root = load_yaml(path);
  try {
    return root[key].as<double>();
  } catch (const YAML::Exception& e) {
    throw IoError(path, std::string("no number '") + key + "': " + e.msg);
  }
}

// The options as the stage uses them, and the texts its keys are made from.
struct Setup {
  PreprocessOptions options;  // checked; the crop box moved into the local frame
  std::string options_text;   // every option, canonical
  std::string survey_text;    // the options the survey depends on, and the offset
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();
};

Setup make_setup(const Project& project, const Eigen::Vector3d& offset) {
  Setup s;
  s.options = preprocess_schema().decode_or_throw(project.stage_section(kName), project.file);
  check_options(s.options);
  s.options_text = preprocess_schema().canonical_text(s.options);
  for (const auto& [name, value] : preprocess_schema().values(s.options))
    if (name == "min_range" || name == "max_range" || name == "crop_box")
      s.survey_text += name + "=" + value + "\n";
  s.survey_text += "offset=" + exact_number(offset.x()) + " " + exact_number(offset.y()) + " " +
                   exact_number(offset.z()) + "\n";
  // Every scan is read in the local frame (file coordinates - offset); the crop box, given in
  // the file frame, moves with it.
  s.offset = offset;
  if (s.options.crop_box.enabled) {
    s.options.crop_box.min -= offset;
    s.options.crop_box.max -= offset;
  }
  return s;
}

// What preprocess needs to know of a raw scan before the project's resolution is decided.
struct Survey {
  std::string key;  // the scan file's bytes, the range limits, the crop box, the offset
  size_t points_in = 0;
  size_t usable = 0;      // valid points in range
  double resolution = 0;  // of those points (scan_resolution); 0 when they cannot tell one
  std::string points;     // SHA-256 of the points as read: the same scan under two names
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();
};

// The offset of the jobs after the survey and of the join: the project's fixed one, or for `auto`
// the one the first scan's survey decided.
Eigen::Vector3d offset_after_survey(const Project& project, const std::vector<Survey>& surveys) {
  return project.coordinate_offset.automatic ? surveys.front().offset : project.coordinate_offset.value;
}

std::string survey_key(const Setup& setup, const ScanEntry& scan) {
  return sha256_text(std::string("preprocess survey ") + kVersion + "\n" + setup.survey_text +
                     "file=" + sha256_file(scan.path) + "\n");
}

Survey survey_of(const PointCloud& cloud, const Setup& setup, std::string key) {
  const PreprocessOptions& options = setup.options;
  Survey s;
  s.key = std::move(key);
  s.offset = setup.offset;
  s.points_in = cloud.size();
  s.points = sha256_bytes(cloud.points.data(), cloud.points.size() * sizeof(Eigen::Vector3f));
  // The resolution of what the range limits and the crop box keep (preprocess_scan applies them
  // again: no-op). A copy only when something would be dropped: a scan of tens of millions of
  // points is large enough without a second one.
  const bool limited = options.min_range.value > 0 || options.max_range.value > 0 || options.crop_box.enabled;
  std::optional<PointCloud> limited_copy;
  if (limited) {
    limited_copy.emplace(cloud);
    drop_out_of_range(*limited_copy, options.min_range.value, options.max_range.value);
    drop_outside_box(*limited_copy, options.crop_box);
  }
  const PointCloud& kept = limited ? *limited_copy : cloud;
  s.usable = static_cast<size_t>(std::count_if(kept.points.begin(), kept.points.end(),
                                               [](const Eigen::Vector3f& p) { return is_valid_point(p); }));
  s.resolution = scan_resolution(kept, 1);
  return s;
}

std::string survey_text(const Survey& s) {
  YAML::Emitter out;
  out << YAML::BeginMap;
  out << YAML::Key << "key" << YAML::Value << s.key;
  out << YAML::Key << "points_in" << YAML::Value << s.points_in;
  out << YAML::Key << "usable" << YAML::Value << s.usable;
  out << YAML::Key << "resolution" << YAML::Value << format_number(s.resolution);
  out << YAML::Key << "points" << YAML::Value << s.points;
  out << YAML::Key << "offset" << YAML::Value << YAML::Flow << YAML::BeginSeq << format_number(s.offset.x())
      << format_number(s.offset.y()) << format_number(s.offset.z()) << YAML::EndSeq;
  out << YAML::EndMap;
  return std::string(out.c_str()) + "\n";
}

Survey read_survey(const std::string& path) {
  const YAML::Node root = load_yaml(path);
  try {
    Survey s;
    s.key = root["key"].as<std::string>();
    s.points_in = root["points_in"].as<size_t>();
    s.usable = root["usable"].as<size_t>();
    s.resolution = root["resolution"].as<double>();
    s.points = root["points"].as<std::string>();
    const YAML::Node o = root["offset"];
    s.offset = Eigen::Vector3d(o[0].as<double>(), o[1].as<double>(), o[2].as<double>());
    return s;
  } catch (const YAML::Exception& e) {
    throw IoError(path, "not a preprocess survey: " + e.msg);
  }
}

// What the surveys decide for the project: which scans are left out, and the median spacing.
struct Scale {
  std::vector<std::string> skipped;  // why a scan is left out, "" when it is used
  double spacing = 0;
  std::vector<std::string> duplicates;  // "a and b": scans holding the same points
};

// Why scan i is left out, "" when it is used; a StageError naming it when small scans fail.
std::string skip_reason(const Project& project, const PreprocessOptions& options, size_t i,
                        const Survey& survey) {
  const size_t usable = survey.usable;
  if (usable >= static_cast<size_t>(options.min_points)) return "";
  const std::string why = usable == 0 ? std::string("no valid point in range")
                                      : "only " + std::to_string(usable) +
                                            " valid points in range, fewer than min_points " +
                                            std::to_string(options.min_points);
  if (!options.skip_small_scans) {
    throw StageError(kName, project.scans[i].path + ": scan '" + project.scans[i].name + "' has " + why +
                                ": too few to register; remove it from the project, lower min_points, "
                                "or set small_scans: skip");
  }
  return why;
}

Scale project_scale(const Project& project, const PreprocessOptions& options,
                    const std::vector<Survey>& surveys) {
  const size_t n = surveys.size();
  Scale scale;
  scale.skipped.assign(n, "");
  for (size_t i = 0; i < n; ++i) scale.skipped[i] = skip_reason(project, options, i, surveys[i]);
  if (std::all_of(scale.skipped.begin(), scale.skipped.end(),
                  [](const std::string& s) { return !s.empty(); }))
    throw StageError(kName, "every scan is below min_points " + std::to_string(options.min_points));
  // The same scan listed twice (a copied file, two names) would register to itself perfectly.
  for (size_t i = 0; i < n; ++i) {
    for (size_t j = 0; j < i; ++j) {
      if (surveys[i].points_in == surveys[j].points_in && surveys[i].points == surveys[j].points) {
        scale.duplicates.push_back(project.scans[j].name + " and " + project.scans[i].name);
        break;
      }
    }
  }
  std::vector<double> measured;
  for (size_t i = 0; i < n; ++i)
    if (scale.skipped[i].empty() && surveys[i].resolution > 0) measured.push_back(surveys[i].resolution);
  if (measured.empty())
    throw StageError(kName, "cannot measure the scan resolution: no scan has two distinct points");
  // One resolution for the project, so an `auto` length means the same in every scan: the
  // sampling's, unless the scans' noise is coarser (see working_resolution).
  scale.spacing = median_of(measured);
  return scale;
}

// The length of the pass that measures each scan's noise: a fixed resolution, else the spacing.
double noise_pass_length(const Setup& setup, double spacing) {
  return setup.options.resolution.automatic ? spacing : setup.options.resolution.value;
}

// The project's resolution: the fixed one, or K x the measured one (working_resolution).
double project_resolution(const Setup& setup, double spacing, double noise) {
  const Length& r = setup.options.resolution;
  return r.automatic ? r.value * working_resolution(spacing, noise) : r.value;
}

// A scan's first pass (at noise_pass_length) measured its noise; the pass at the project's
// resolution made its cloud. The keys name what each was made from.
std::string noise_key(const Setup& setup, const Survey& survey, double length) {
  return sha256_text(std::string("preprocess noise ") + kVersion + "\n" + survey.key + "\n" +
                     setup.options_text + "at=" + exact_number(length) + "\n");
}
std::string cloud_key(const std::string& noise_key, double resolution) {
  return sha256_text(noise_key + "\nresolution=" + exact_number(resolution) + "\n");
}

// One scan's entry of summary.yaml and of the metrics, with the keys it was made from.
struct ScanRecord {
  std::string key;        // cloud_key
  double project_resolution = 0;  // what the cloud was made at
  std::string noise_key;  // of the pass that measured `noise`
  PreprocessSummary summary;
  double noise = 0;
  std::string skipped;
  double seconds = 0;  // metrics only
};

ScanRecord skipped_record(const Survey& survey, const std::string& why) {
  ScanRecord r;
  r.summary.points_in = survey.points_in;
  r.skipped = why;
  return r;
}

std::string record_text(const ScanRecord& r) {
  const PreprocessSummary& s = r.summary;
  YAML::Emitter out;
  out << YAML::BeginMap;
  out << YAML::Key << "key" << YAML::Value << r.key;
  out << YAML::Key << "noise_key" << YAML::Value << r.noise_key;
  out << YAML::Key << "project_resolution" << YAML::Value << format_number(r.project_resolution);
  out << YAML::Key << "points_in" << YAML::Value << s.points_in;
  out << YAML::Key << "invalid" << YAML::Value << s.invalid;
  out << YAML::Key << "out_of_range" << YAML::Value << s.out_of_range;
  out << YAML::Key << "cropped" << YAML::Value << s.cropped;
  out << YAML::Key << "outliers" << YAML::Value << s.outliers;
  out << YAML::Key << "no_normal" << YAML::Value << s.no_normal;
  out << YAML::Key << "points_out" << YAML::Value << s.points_out;
  out << YAML::Key << "resolution" << YAML::Value << format_number(s.resolution);
  out << YAML::Key << "noise" << YAML::Value << format_number(r.noise);
  out << YAML::Key << "voxel_size" << YAML::Value << format_number(s.voxel_size);
  out << YAML::Key << "orientation" << YAML::Value << s.orientation;
  out << YAML::Key << "turned_by_grid" << YAML::Value << s.normals.flipped_by_reference;
  out << YAML::Key << "grid_normals" << YAML::Value << s.grid.with_normal;
  out << YAML::Key << "grid_long_triangles" << YAML::Value << s.grid.long_triangles;
  if (!s.projection.empty()) out << YAML::Key << "projection" << YAML::Value << s.projection;
  if (!r.skipped.empty()) out << YAML::Key << "skipped" << YAML::Value << r.skipped;
  out << YAML::EndMap;
  return std::string(out.c_str()) + "\n";
}

ScanRecord read_record(const std::string& path) {
  const YAML::Node root = load_yaml(path);
  try {
    ScanRecord r;
    PreprocessSummary& s = r.summary;
    r.key = root["key"].as<std::string>();
    r.noise_key = root["noise_key"].as<std::string>();
    r.project_resolution = root["project_resolution"].as<double>();
    s.points_in = root["points_in"].as<size_t>();
    s.invalid = root["invalid"].as<size_t>();
    s.out_of_range = root["out_of_range"].as<size_t>();
    s.cropped = root["cropped"].as<size_t>();
    s.outliers = root["outliers"].as<size_t>();
    s.no_normal = root["no_normal"].as<size_t>();
    s.points_out = root["points_out"].as<size_t>();
    s.resolution = root["resolution"].as<double>();
    r.noise = root["noise"].as<double>();
    s.voxel_size = root["voxel_size"].as<double>();
    s.orientation = root["orientation"].as<std::string>();
    s.normals.flipped_by_reference = root["turned_by_grid"].as<size_t>();
    s.grid.with_normal = root["grid_normals"].as<size_t>();
    s.grid.long_triangles = root["grid_long_triangles"].as<size_t>();
    if (root["projection"]) s.projection = root["projection"].as<std::string>();
    if (root["skipped"]) r.skipped = root["skipped"].as<std::string>();
    return r;
  } catch (const YAML::Exception& e) {
    throw IoError(path, "not a preprocess scan record: " + e.msg);
  }
}

// The record of an earlier run, when there is a readable one.
std::optional<ScanRecord> earlier_record(const std::string& path) {
  if (!file_exists(path)) return std::nullopt;
  try {
    return read_record(path);
  } catch (const IoError&) {
    return std::nullopt;
  }
}

// One scan preprocessed at `resolution`, from `raw` when the caller holds the scan, else read
// again. Errors name the scan's file.
PreprocessResult process_scan(const Setup& setup, const ScanEntry& scan, const Survey& survey,
                              double resolution, PointCloud raw, bool have_raw, int threads,
                              const CancelToken* cancel) {
  try {
    if (!have_raw) raw = read_point_cloud(scan.path, survey.offset);
    return preprocess_scan(std::move(raw), setup.options, resolution, threads, cancel, survey.resolution);
  } catch (const StageError& e) {
    throw StageError(kName, scan.path + ": " + bare_message(e));
  }
}

double own_noise(const PointCloud& cloud) {
  return self_plane_noise(cloud, KdTree(cloud.points), cloud.points, 1);
}

ScanRecord record_of(const PreprocessSummary& summary, double noise) {
  ScanRecord r;
  r.summary = summary;
  r.noise = noise;
  r.seconds = summary.seconds;
  return r;
}

double project_noise_of(const std::vector<ScanRecord>& records) {
  std::vector<double> noisy;
  for (const auto& r : records)
    if (r.noise > 0) noisy.push_back(r.noise);
  return noisy.empty() ? 0.0 : median_of(noisy);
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

  // What later stages read, and the surveys and records a run reuses.
  std::vector<std::string> outputs(const Project& project, const Workspace& ws) const override {
    std::vector<std::string> out = preprocess_outputs(project, ws);
    for (const auto& scan : project.scans) {
      out.push_back(survey_path(ws, scan.name));
      out.push_back(record_path(ws, scan.name));
    }
    return out;
  }

  void run(StageContext& context) const override;

  // The jobs per scan: the survey of the raw scan; the pass at the spacing, which measures the
  // noise; the pass at the project's resolution (the first pass's cloud again when the two agree).
  // With a fixed resolution a scan's steps read that scan's files alone.
  std::vector<ScanStep> scan_steps(const Project& project) const override {
    const bool every = make_setup(project, Eigen::Vector3d::Zero()).options.resolution.automatic;
    return {{"survey", {"survey/{scan}.yaml"}, false, "", false},
            {"at_spacing", {"at_spacing/{scan}.ply", "at_spacing/{scan}.yaml"}, true, kSpacingFile, every},
            {"at_resolution", {"{scan}.ply", "scans/{scan}.yaml"}, false, kResolutionFile, every}};
  }
  // A scan's jobs read its file, and with an `auto` offset the first scan's (the offset's).
  std::vector<std::string> scan_step_inputs(const Project& project, const Workspace&,
                                            const ScanEntry& scan) const override {
    std::vector<std::string> files = {scan.path};
    if (project.coordinate_offset.automatic && project.scans.front().path != scan.path)
      files.push_back(project.scans.front().path);
    return files;
  }
  void run_scan_step(StageContext& context, size_t step, const ScanEntry& scan) const override;
  void gather_scan_step(StageContext& context, size_t step) const override;
  void join_scans(StageContext& context) const override;

 private:
  void finish(StageContext& context, const Setup& setup, const Scale& scale,
              const std::vector<ScanRecord>& records, double resolution,
              std::chrono::steady_clock::time_point start) const;
};

void PreprocessStage::run(StageContext& context) const {
  const auto start = std::chrono::steady_clock::now();
  const Project& project = *context.project;
  const Workspace& ws = *context.workspace;
  const int threads = std::max(1, context.threads);
  auto checkpoint = [&] {
    if (context.cancel) context.cancel->check();
  };
  const size_t n = project.scans.size();
  if (n == 0) throw StageError(kName, "the project has no scans");
  const Setup setup = make_setup(project, resolve_coordinate_offset(project));

  // Survey every scan (in parallel over files); the survey of the run before stands for a scan
  // whose file and survey options did not change. A scan read here is kept for its first pass.
  std::vector<PointCloud> clouds(n);
  std::vector<char> have(n, 0);  // not vector<bool>: written from several threads
  std::vector<Survey> surveys(n);
  ProgressCounter reading(context.progress, kName, "reading scans", n);
  parallel_each(n, threads, context.cancel, [&](size_t i) {
    const ScanEntry& scan = project.scans[i];
    std::string key = survey_key(setup, scan);
    if (file_exists(survey_path(ws, scan.name))) {
      try {
        Survey earlier = read_survey(survey_path(ws, scan.name));
        if (earlier.key == key) {
          surveys[i] = std::move(earlier);
          reading.add();
          return;
        }
      } catch (const IoError&) {
      }
    }
    clouds[i] = read_point_cloud(scan.path, setup.offset);
    have[i] = 1;
    surveys[i] = survey_of(clouds[i], setup, std::move(key));
    reading.add();
  });
  const Scale scale = project_scale(project, setup.options, surveys);

  // The pass at the spacing measures each scan's noise; a scan whose record says it was measured
  // from the same survey, options and spacing keeps it. Its cloud stays for the second pass: the
  // pass at the noise's scale, when the noise exceeds the sampling, reads the scans again rather
  // than keeping a raw copy of each (reading is a small share of the stage; memory at tens of
  // millions of points is not).
  std::vector<std::optional<ScanRecord>> earlier(n);
  std::vector<ScanRecord> records(n);
  std::vector<std::optional<PreprocessResult>> first(n);
  const double pass = noise_pass_length(setup, scale.spacing);
  {
    ProgressCounter processing(context.progress, kName, "scans", n);
    for (size_t i = 0; i < n; ++i) {
      checkpoint();
      earlier[i] = earlier_record(record_path(ws, project.scans[i].name));
      const std::string nk = noise_key(setup, surveys[i], pass);
      if (!scale.skipped[i].empty()) {
        records[i] = skipped_record(surveys[i], scale.skipped[i]);
      } else if (earlier[i] && earlier[i]->noise_key == nk) {
        records[i] = *earlier[i];
        records[i].seconds = 0;
      } else {
        first[i] = process_scan(setup, project.scans[i], surveys[i], pass, std::move(clouds[i]), have[i] != 0,
                                threads, context.cancel);
        records[i] = record_of(first[i]->summary, 0.0);
      }
      clouds[i] = PointCloud();
      records[i].noise_key = nk;
      processing.add();
    }
  }
  parallel_each(n, threads, context.cancel, [&](size_t i) {
    if (first[i]) records[i].noise = own_noise(first[i]->cloud);
  });
  const double resolution = project_resolution(setup, scale.spacing, project_noise_of(records));

  // The clouds at the project's resolution: the earlier run's where its key matches, the first
  // pass's where the resolution is the spacing, else a second pass.
  size_t reused = 0;
  {
    std::unique_ptr<ProgressCounter> again;
    for (size_t i = 0; i < n; ++i) {
      checkpoint();
      const ScanEntry& scan = project.scans[i];
      const std::string key = cloud_key(records[i].noise_key, resolution);
      const std::string cloud_path = preprocessed_cloud_path(ws, scan.name);
      if (scale.skipped[i].empty() && earlier[i] && earlier[i]->key == key && !first[i] &&
          file_exists(cloud_path)) {
        records[i].key = key;
        ++reused;
        continue;
      }
      PreprocessResult result;
      if (!scale.skipped[i].empty()) {
        // Written empty, so every later stage sees one file per scan.
      } else if (first[i] && resolution == pass) {
        result = std::move(*first[i]);
      } else {
        if (!again)
          again = std::make_unique<ProgressCounter>(
              context.progress, kName,
              resolution > pass ? "scans at the noise's scale" : "scans at the resolution", n);
        first[i].reset();
        result =
            process_scan(setup, scan, surveys[i], resolution, PointCloud(), false, threads, context.cancel);
        again->add();
      }
      first[i].reset();
      const double noise = records[i].noise;
      const std::string nk = records[i].noise_key;
      const std::string skipped = records[i].skipped;
      if (skipped.empty()) {
        records[i] = record_of(result.summary, noise);
        records[i].noise_key = nk;
      }
      records[i].key = key;
      write_point_cloud(cloud_path, result.cloud);
    }
  }
  if (reused > 0)
    ProgressCounter(context.progress, kName, "scans reused from the last run", reused).add(reused);
  for (size_t i = 0; i < n; ++i) {
    records[i].project_resolution = resolution;
    atomic_write_text(survey_path(ws, project.scans[i].name), survey_text(surveys[i]));
    atomic_write_text(record_path(ws, project.scans[i].name), record_text(records[i]));
  }
  finish(context, setup, scale, records, resolution, start);
}

void PreprocessStage::run_scan_step(StageContext& context, size_t step, const ScanEntry& scan) const {
  const Project& project = *context.project;
  const Workspace& ws = *context.workspace;
  const int threads = std::max(1, context.threads);
  const size_t n = project.scans.size();
  size_t at = n;
  for (size_t i = 0; i < n; ++i)
    if (project.scans[i].name == scan.name) at = i;
  if (at == n) throw StageError(kName, "no scan named '" + scan.name + "' in the project");

  if (step == 0) {
    const Setup setup = make_setup(project, resolve_coordinate_offset(project));
    const PointCloud cloud = read_point_cloud(scan.path, setup.offset);
    atomic_write_text(survey_path(ws, scan.name),
                      survey_text(survey_of(cloud, setup, survey_key(setup, scan))));
    return;
  }
  if (step > 2) throw StageError(kName, "has no step " + std::to_string(step));
  // The later steps read their scan's files and what the gather jobs took from every scan's (the
  // spacing, the resolution), or with a fixed resolution nothing else. The offset is the one the
  // survey was made with; the join checks that every survey agrees.
  const Survey survey = read_survey(survey_path(ws, scan.name));
  const Setup setup = make_setup(project, survey.offset);
  const bool fixed = !setup.options.resolution.automatic;
  const std::string skipped = skip_reason(project, setup.options, at, survey);
  const std::string gathered = ws.file(kName, step == 1 ? kSpacingFile : kResolutionFile);
  const double pass = fixed ? setup.options.resolution.value : read_gathered(gathered, "spacing");
  const std::string nk = noise_key(setup, survey, pass);

  if (step == 1) {
    PreprocessResult result;
    ScanRecord record = skipped_record(survey, skipped);
    if (skipped.empty()) {
      result = process_scan(setup, scan, survey, pass, PointCloud(), false, threads, context.cancel);
      record = record_of(result.summary, own_noise(result.cloud));
    }
    record.noise_key = nk;
    write_point_cloud(first_cloud_path(ws, scan.name), result.cloud);
    atomic_write_text(first_record_path(ws, scan.name), record_text(record));
    return;
  }
  const double resolution = fixed ? pass : read_gathered(gathered, "resolution");
  const std::string first = first_record_path(ws, scan.name);
  ScanRecord record = read_record(first);
  if (record.noise_key != nk)
    throw IoError(first,
                  "made from another survey or other options than the workspace's now: run its "
                  "at_spacing step again");
  if (!skipped.empty() || resolution == pass) {
    atomic_link_or_copy(first_cloud_path(ws, scan.name), preprocessed_cloud_path(ws, scan.name));
  } else {
    const PreprocessResult result =
        process_scan(setup, scan, survey, resolution, PointCloud(), false, threads, context.cancel);
    record = record_of(result.summary, record.noise);
    record.noise_key = nk;
    write_point_cloud(preprocessed_cloud_path(ws, scan.name), result.cloud);
  }
  record.key = cloud_key(nk, resolution);
  record.project_resolution = resolution;
  atomic_write_text(record_path(ws, scan.name), record_text(record));
}

// Before the pass at the spacing: the spacing, from every survey. Before the pass at the
// resolution: the resolution, from every scan's noise (each checked against today's surveys).
void PreprocessStage::gather_scan_step(StageContext& context, size_t step) const {
  const Project& project = *context.project;
  const Workspace& ws = *context.workspace;
  if (step != 1 && step != 2) throw StageError(kName, "step " + std::to_string(step) + " gathers nothing");
  std::vector<Survey> surveys;
  for (const auto& s : project.scans) surveys.push_back(read_survey(survey_path(ws, s.name)));
  const Setup setup = make_setup(project, offset_after_survey(project, surveys));
  const Scale scale = project_scale(project, setup.options, surveys);
  YAML::Emitter out;
  out << YAML::BeginMap << YAML::Key << "spacing" << YAML::Value << format_number(scale.spacing);
  if (step == 2) {
    const double pass = noise_pass_length(setup, scale.spacing);
    std::vector<ScanRecord> firsts;
    for (size_t i = 0; i < project.scans.size(); ++i) {
      const std::string path = first_record_path(ws, project.scans[i].name);
      firsts.push_back(read_record(path));
      if (firsts.back().noise_key != noise_key(setup, surveys[i], pass))
        throw IoError(path,
                      "made from another survey or other options than the workspace's now: run its "
                      "at_spacing step again");
    }
    out << YAML::Key << "resolution" << YAML::Value
        << format_number(project_resolution(setup, scale.spacing, project_noise_of(firsts)));
  }
  out << YAML::EndMap;
  atomic_write_text(ws.file(kName, step == 1 ? kSpacingFile : kResolutionFile),
                    std::string(out.c_str()) + "\n");
}

void PreprocessStage::join_scans(StageContext& context) const {
  const auto start = std::chrono::steady_clock::now();
  const Project& project = *context.project;
  const Workspace& ws = *context.workspace;
  const size_t n = project.scans.size();
  if (n == 0) throw StageError(kName, "the project has no scans");
  // The surveys must be of today's scan files, and each record of today's surveys and options.
  std::vector<Survey> surveys;
  for (const auto& s : project.scans) surveys.push_back(read_survey(survey_path(ws, s.name)));
  const Setup setup = make_setup(project, offset_after_survey(project, surveys));
  for (size_t i = 0; i < n; ++i) {
    if (surveys[i].key != survey_key(setup, project.scans[i]))
      throw IoError(
          survey_path(ws, project.scans[i].name),
          "made from another scan file or other options than the workspace's now: run its survey again");
  }
  const Scale scale = project_scale(project, setup.options, surveys);
  std::vector<ScanRecord> records;
  for (const auto& s : project.scans) records.push_back(read_record(record_path(ws, s.name)));
  const double resolution = project_resolution(setup, scale.spacing, project_noise_of(records));
  const double pass = noise_pass_length(setup, scale.spacing);
  for (size_t i = 0; i < n; ++i) {
    if (records[i].key != cloud_key(noise_key(setup, surveys[i], pass), resolution))
      throw IoError(
          record_path(ws, project.scans[i].name),
          "made from another survey or other options than the workspace's now: run its steps again");
  }
  finish(context, setup, scale, records, resolution, start);
}

// summary.yaml, the metrics and the status lines, from every scan's record.
void PreprocessStage::finish(StageContext& context, const Setup& setup, const Scale& scale,
                             const std::vector<ScanRecord>& records, double resolution,
                             std::chrono::steady_clock::time_point start) const {
  const Project& project = *context.project;
  const Workspace& ws = *context.workspace;
  const PreprocessOptions& options = setup.options;
  const size_t n = project.scans.size();
  const double project_noise = project_noise_of(records);
  const Eigen::Vector3d& offset = setup.offset;

  YAML::Emitter summary;
  summary << YAML::BeginMap;
  summary << YAML::Key << "resolution" << YAML::Value << format_number(resolution);
  summary << YAML::Key << "spacing" << YAML::Value << format_number(scale.spacing);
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
    const ScanEntry& scan = project.scans[i];
    const PreprocessSummary& s = records[i].summary;
    summary << YAML::BeginMap;
    summary << YAML::Key << "name" << YAML::Value << scan.name;
    summary << YAML::Key << "file" << YAML::Value << scan.name + ".ply";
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
    summary << YAML::Key << "noise" << YAML::Value << format_number(records[i].noise);
    summary << YAML::Key << "voxel_size" << YAML::Value << format_number(s.voxel_size);
    summary << YAML::Key << "orientation" << YAML::Value << s.orientation;
    summary << YAML::Key << "turned_by_grid" << YAML::Value << s.normals.flipped_by_reference;
    if (!records[i].skipped.empty()) summary << YAML::Key << "skipped" << YAML::Value << records[i].skipped;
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
    m["noise"] = records[i].noise;
    m["orientation"] = s.orientation;
    m["grid_normals"] = s.grid.with_normal;
    m["grid_long_triangles"] = s.grid.long_triangles;
    m["turned_by_grid"] = s.normals.flipped_by_reference;
    m["seconds"] = records[i].seconds;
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
  context.metrics["spacing"] = scale.spacing;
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
                            thousands(total_out) + " points, resolution " +
                            readable_length(resolution, project.units) + " (spacing " +
                            readable_length(scale.spacing, project.units) + ", noise " +
                            readable_length(project_noise, project.units) + ")");
  for (size_t i = 0; i < n; ++i) {
    if (!scale.skipped[i].empty())
      context.summary.push_back("warning: skipped scan " + project.scans[i].name + " (" + scale.skipped[i] +
                                "): it takes no part in the registration or the mesh");
  }
  for (const auto& d : scale.duplicates)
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

std::string scan_record_path(const Workspace& ws, const std::string& scan) { return record_path(ws, scan); }

ScanOutcome read_scan_outcome(const Workspace& ws, const std::string& scan) {
  const ScanRecord r = read_record(record_path(ws, scan));
  if (!(r.project_resolution > 0))
    throw IoError(record_path(ws, scan), "no positive 'project_resolution' in the scan's record");
  return ScanOutcome{r.project_resolution, !r.skipped.empty()};
}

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
