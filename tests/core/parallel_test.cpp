// parallel_each: every item runs once, the failure of the lowest index is the one reported for
// any thread count, and a cancel request stops the loop with Cancelled.
#include "pipeline/core/parallel.h"

#include <gtest/gtest.h>

#include <atomic>
#include <stdexcept>
#include <string>
#include <vector>

#include "pipeline/core/errors.h"

namespace s2m {
namespace {

TEST(ParallelEach, RunsEveryItemOnceIntoItsSlot) {
  for (int threads : {1, 2, 0}) {
    std::vector<int> slot(1000, 0);
    parallel_each(slot.size(), threads, nullptr, [&](size_t i) { slot[i] += static_cast<int>(i) + 1; });
    for (size_t i = 0; i < slot.size(); ++i) ASSERT_EQ(slot[i], static_cast<int>(i) + 1) << threads << " threads";
  }
}

TEST(ParallelEach, RethrowsTheFailureOfTheLowestIndex) {
  for (int threads : {1, 2}) {
    std::atomic<int> ran{0};
    try {
      parallel_each(100, threads, nullptr, [&](size_t i) {
        ++ran;
        if (i == 70 || i == 30 || i == 90) throw std::runtime_error("item " + std::to_string(i));
      });
      FAIL() << "no exception";
    } catch (const std::runtime_error& e) {
      EXPECT_EQ(std::string(e.what()), "item 30") << threads << " threads";
    }
    EXPECT_EQ(ran.load(), 100) << "the other items still run";
  }
}

TEST(ParallelEach, ACancelRequestSkipsTheRestAndThrowsCancelled) {
  CancelToken cancel;
  std::atomic<int> ran{0};
  EXPECT_THROW(parallel_each(1000, 1, &cancel,
                             [&](size_t i) {
                               ++ran;
                               if (i == 9) cancel.request();
                             }),
               Cancelled);
  EXPECT_EQ(ran.load(), 10);  // one thread: items 0..9, then every later one is skipped
}

}  // namespace
}  // namespace s2m
