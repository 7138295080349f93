// One item per thread at a time over a list of independent work items (scans, pairs), for the
// stages' outer loops: results go to pre-sized slots the caller owns, errors are reported as if
// the loop had run in order.
#pragma once

#include <cstddef>
#include <functional>

#include "pipeline/core/progress.h"

namespace s2m {

// The OpenMP thread count for a `threads` option: `requested` when positive, else all threads
// OpenMP would use (0 = all).
int omp_threads(int requested);

// Runs fn(i) for every i in [0, n) on `threads` OpenMP threads (0 = all), items handed out one
// at a time (dynamic schedule: uneven items and a busy core balance out). Items not started when
// `cancel` is requested are skipped, and Cancelled is thrown after the loop. An exception from
// fn is kept, and the one of the lowest index is rethrown after the loop, so a failure names the
// same item for any thread count.
void parallel_each(size_t n, int threads, const CancelToken* cancel, const std::function<void(size_t)>& fn);

}  // namespace s2m
