// Progress reporting and cancellation. Library code calls the sink; the CLI decides how to
// render it (a bar on a terminal, periodic lines in a log). The token is checked at safe points.
#pragma once

#include <atomic>
#include <cstddef>
#include <functional>
#include <string>

namespace s2m {

struct ProgressEvent {
  std::string stage;  // e.g. "preprocess"
  std::string task;   // what is being worked on, e.g. a scan name
  size_t done = 0;    // units of work finished
  size_t total = 0;   // units of work in all (0 = unknown)
};

using ProgressSink = std::function<void(const ProgressEvent&)>;

// Set from a signal handler or another thread; read at safe points.
class CancelToken {
 public:
  void request() { flag_.store(true, std::memory_order_relaxed); }
  bool requested() const { return flag_.load(std::memory_order_relaxed); }
  // Throws Cancelled when a stop was requested.
  void check() const;

 private:
  std::atomic<bool> flag_{false};
};

// Counts finished work items from many threads and forwards to a sink.
class ProgressCounter {
 public:
  ProgressCounter(const ProgressSink* sink, std::string stage, std::string task, size_t total);
  void add(size_t n = 1);  // thread-safe

 private:
  const ProgressSink* sink_;
  std::string stage_;
  std::string task_;
  size_t total_;
  std::atomic<size_t> done_{0};
};

}  // namespace s2m
