// Fuzz target: KITTI Velodyne .bin scans through read_point_cloud.
#include <cstddef>
#include <cstdint>

#include "pipeline/core/scan_io.h"
#include "tests/fuzz/fuzz_support.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const std::string name = "input.bin";
  const std::string path = s2m::fuzz::write_input(data, size, name);
  return s2m::fuzz::run_reader([&] { s2m::read_point_cloud(path); });
}
