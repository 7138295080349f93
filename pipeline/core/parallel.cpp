#include "pipeline/core/parallel.h"

#include <omp.h>

#include <exception>
#include <vector>

namespace s2m {

int omp_threads(int requested) { return requested > 0 ? requested : omp_get_max_threads(); }

void parallel_each(size_t n, int threads, const CancelToken* cancel, const std::function<void(size_t)>& fn) {
  std::vector<std::exception_ptr> errors(n);
  const int nt = omp_threads(threads);
#pragma omp parallel for num_threads(nt) schedule(dynamic, 1)
  for (long long li = 0; li < static_cast<long long>(n); ++li) {
    const size_t i = static_cast<size_t>(li);
    try {
      if (cancel && cancel->requested()) continue;
      fn(i);
    } catch (...) {
      errors[i] = std::current_exception();
    }
  }
  if (cancel) cancel->check();
  for (const auto& e : errors)
    if (e) std::rethrow_exception(e);
}

}  // namespace s2m
