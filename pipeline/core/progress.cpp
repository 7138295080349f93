#include "pipeline/core/progress.h"

#include <mutex>

#include "pipeline/core/errors.h"

namespace s2m {

void CancelToken::check() const {
  if (requested()) throw Cancelled();
}

ProgressCounter::ProgressCounter(const ProgressSink* sink, std::string stage, std::string task, size_t total)
    : sink_(sink), stage_(std::move(stage)), task_(std::move(task)), total_(total) {}

void ProgressCounter::add(size_t n) {
  const size_t done = done_.fetch_add(n) + n;
  if (sink_ == nullptr || !*sink_) return;
  static std::mutex mutex;  // the sink need not be thread-safe
  std::lock_guard<std::mutex> lock(mutex);
  (*sink_)(ProgressEvent{stage_, task_, done, total_});
}

}  // namespace s2m
