// Captures what OpenMesh prints on its global streams, for the library code that calls it (which
// must not print): its messages become part of the error or report instead.
#pragma once

#include <OpenMesh/Core/System/omstream.hh>

#include <algorithm>
#include <cctype>
#include <iostream>
#include <mutex>
#include <sstream>
#include <string>

namespace s2m {

// OpenMesh reports problems on its global omerr/omlog streams (std::cerr by default). Library
// code must not print, so while OpenMesh works (a file read or written, a mesh built) those streams go into a buffer whose
// text becomes part of the error. The mutex serialises users of the global streams.
class OpenMeshMessages {
 public:
  OpenMeshMessages() : lock_(mutex()) {
    for (size_t s = 0; s < kStreams; ++s) {
      for (size_t t = 0; t < kTargets; ++t) detached_[s][t] = stream(s).disconnect(target(t));
    }
    omerr().connect(buffer_);
    omlog().connect(discard_);
    omout().connect(discard_);
  }
  ~OpenMeshMessages() {
    for (size_t s = 0; s < kStreams; ++s) stream(s).flush();
    omerr().disconnect(buffer_);
    omlog().disconnect(discard_);
    omout().disconnect(discard_);
    for (size_t s = 0; s < kStreams; ++s) {
      for (size_t t = 0; t < kTargets; ++t) {
        if (detached_[s][t]) stream(s).connect(target(t));
      }
    }
  }
  OpenMeshMessages(const OpenMeshMessages&) = delete;
  OpenMeshMessages& operator=(const OpenMeshMessages&) = delete;

  // OpenMesh's messages so far, on one line ("" when it said nothing).
  std::string text() {
    omerr().flush();
    std::string s = buffer_.str();
    std::replace(s.begin(), s.end(), '\n', ' ');
    while (!s.empty() && std::isspace(static_cast<unsigned char>(s.back()))) s.pop_back();
    return s;
  }

 private:
  static constexpr size_t kStreams = 3;
  static constexpr size_t kTargets = 3;
  static OpenMesh::mostream& stream(size_t s) { return s == 0 ? omerr() : (s == 1 ? omlog() : omout()); }
  static std::ostream& target(size_t t) { return t == 0 ? std::cerr : (t == 1 ? std::clog : std::cout); }
  static std::mutex& mutex() {
    static std::mutex m;
    return m;
  }
  std::lock_guard<std::mutex> lock_;
  std::ostringstream buffer_;
  std::ostringstream discard_;
  bool detached_[kStreams][kTargets] = {};
};

}  // namespace s2m
