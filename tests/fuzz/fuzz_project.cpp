// Fuzz target: the project YAML (load_project). The input is the project file; the folder beside
// it holds a few scans and a .conf so that scan lists, folders and initial_poses can resolve.
#include <Eigen/Core>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <fstream>

#include "config/project.h"
#include "config/schema.h"
#include "tests/fuzz/fuzz_support.h"

namespace {

enum class Mode { kFast, kAccurate };

// A stage section with one option of each kind the schemas decode (integer range, length,
// choice, flag, number, text, vector), so the fuzzer reaches the option decoding too.
struct FuzzOptions {
  int iterations = 30;
  s2m::Length radius = s2m::Length::Auto(2.0);
  Mode mode = Mode::kFast;
  bool enabled = true;
  double weight = 1.5;
  std::string label;
  Eigen::Vector3d up{0.0, 0.0, 1.0};
};

const std::vector<const s2m::SectionSchema*>& schemas() {
  static const s2m::Schema<FuzzOptions> schema = [] {
    s2m::Schema<FuzzOptions> s("test", "stage for the fuzzer");
    s.option("iterations", &FuzzOptions::iterations, "", s2m::Range::Closed(1, 100), "iteration cap")
        .option("radius", &FuzzOptions::radius, s2m::Range::Positive(), "search radius")
        .choice("mode", &FuzzOptions::mode, {{"fast", Mode::kFast}, {"accurate", Mode::kAccurate}},
                "speed or accuracy")
        .option("enabled", &FuzzOptions::enabled, "switch")
        .option("weight", &FuzzOptions::weight, "", s2m::Range::AtLeast(0), "a weight")
        .option("label", &FuzzOptions::label, "a name")
        .option("up", &FuzzOptions::up, "", "up direction");
    return s;
  }();
  static const std::vector<const s2m::SectionSchema*> list = {&schema};
  return list;
}

void put(const std::string& path, const std::string& text) {
  std::filesystem::create_directories(std::filesystem::path(path).parent_path());
  std::ofstream(path, std::ios::binary) << text;
}

// Scans the project may name: load_project only checks that they exist.
void make_fixture(const std::string& dir) {
  put(dir + "/a.ply", "ply\n");
  put(dir + "/b.xyz", "0 0 0\n");
  put(dir + "/scans/a.ply", "ply\n");
  put(dir + "/scans/c.ply", "ply\n");
  put(dir + "/scans/d.pcd", "");
  put(dir + "/poses.conf", "bmesh a.ply 0 0 0 0 0 0 1\nbmesh b.xyz 1 2 3 0 0 0 1\n");
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const bool fixture = (make_fixture(s2m::fuzz::temp_dir()), true);
  (void)fixture;
  const std::string path = s2m::fuzz::write_input(data, size, "project.yaml");
  return s2m::fuzz::run_reader([&] {
    const s2m::Project p = s2m::load_project(path, schemas());
    // The runner digests each validated section's canonical form; it must not fail on what loaded.
    schemas()[0]->canonical(p.stage_section("test"));
  });
}
