// Fuzz target: the workspace manifest (read_manifest).
#include <cstddef>
#include <cstdint>

#include "pipeline/app/manifest.h"
#include "tests/fuzz/fuzz_support.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const std::string name = "manifest.yaml";
  const std::string path = s2m::fuzz::write_input(data, size, name);
  return s2m::fuzz::run_reader([&] { s2m::read_manifest(path); });
}
