// Shared by the fuzz targets: the fuzz input as a file for the readers that take a path, and the
// rule that the library's typed errors (s2m::Error) are expected outcomes, anything else a finding.
#pragma once

#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <string>

#include "pipeline/core/errors.h"

namespace s2m::fuzz {

// A per-process temporary directory, created on first use and removed at exit. Held on the heap
// so that it still exists when the exit handler runs (after static destructors).
inline const std::string& temp_dir() {
  static const std::string* const dir = [] {
    std::string pattern = (std::filesystem::temp_directory_path() / "s2m-fuzz-XXXXXX").string();
    if (!mkdtemp(pattern.data())) {
      std::perror("mkdtemp");
      std::abort();
    }
    std::atexit([] {
      std::error_code ec;
      std::filesystem::remove_all(temp_dir(), ec);
    });
    return new std::string(pattern);
  }();
  return *dir;
}

// Writes the input to DIR/NAME (the same file on every call, so no file system churn) and
// returns its path.
inline std::string write_input(const uint8_t* data, size_t size, const std::string& name) {
  const std::string path = temp_dir() + "/" + name;
  std::ofstream out(path, std::ios::binary | std::ios::trunc);
  out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
  out.close();
  if (!out) {
    std::perror(path.c_str());
    std::abort();
  }
  return path;
}

// Runs `read`; a thrown s2m::Error is a reader saying "bad input", which is what it should do.
// Every other exception escapes, and libFuzzer reports it as a crash. With S2M_FUZZ_VERBOSE set,
// each input's outcome is printed (for checking what a corpus file exercises).
template <typename F>
int run_reader(F&& read) {
  static const bool verbose = std::getenv("S2M_FUZZ_VERBOSE") != nullptr;
  try {
    read();
    if (verbose) std::fprintf(stderr, "read\n");
  } catch (const s2m::Error& e) {
    if (verbose) std::fprintf(stderr, "rejected: %s\n", e.what());
  }
  return 0;
}

}  // namespace s2m::fuzz
