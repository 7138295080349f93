// Fuzz target: Stanford .conf pose files (read_conf), then matching their entries to scan names.
#include <cstddef>
#include <cstdint>

#include "pipeline/core/conf.h"
#include "tests/fuzz/fuzz_support.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string path = s2m::fuzz::write_input(data, size, "input.conf");
  return s2m::fuzz::run_reader([&] {
    const s2m::ConfFile conf = s2m::read_conf(path);
    // The matching step is what load_project does with a .conf's file names.
    s2m::match_conf_poses(conf, {"/d/bun000.ply", "/d/scan.xyz"}, {"bun000", "scan"});
  });
}
