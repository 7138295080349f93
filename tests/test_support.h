// Shared helpers for tests: where the shared datasets are, and scratch folders.
#pragma once

#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <string>

namespace s2m::test {

// The shared datasets folder ($SCAN2MESH_DATA, else ../shared/datasets beside the source tree),
// or "" when neither exists.
inline std::string datasets_dir() {
  namespace fs = std::filesystem;
  if (const char* env = std::getenv("SCAN2MESH_DATA"); env && *env && fs::is_directory(env)) return env;
  const fs::path shared = fs::path(S2M_SOURCE_DIR).parent_path() / "shared" / "datasets";
  return fs::is_directory(shared) ? shared.string() : "";
}

inline std::string bunny_dir() {
  const std::string d = datasets_dir();
  if (d.empty()) return "";
  const std::string b = d + "/stanford-bunny";
  return std::filesystem::is_directory(b) ? b : "";
}

// A fresh, empty folder under the build tree for one test. The process id is part of the name:
// ctest runs test cases as parallel processes, and two of them asking for the same name (a shared
// simulation helper) must not delete each other's files.
inline std::string scratch_dir(const std::string& name) {
  namespace fs = std::filesystem;
  const fs::path p = fs::path(S2M_BINARY_DIR) / "test-scratch" / (name + "." + std::to_string(::getpid()));
  fs::remove_all(p);
  fs::create_directories(p);
  return p.string();
}

}  // namespace s2m::test
