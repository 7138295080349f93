// Fuzz target: a workspace's pairs.yaml (read_pairs).
#include <cstddef>
#include <cstdint>

#include "pipeline/core/pairs.h"
#include "tests/fuzz/fuzz_support.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const std::string name = "pairs.yaml";
  const std::string path = s2m::fuzz::write_input(data, size, name);
  return s2m::fuzz::run_reader([&] { s2m::read_pairs(path); });
}
