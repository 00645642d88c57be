#include "denoise/parallel_for.h"

#include <gtest/gtest.h>

#include <stdexcept>
#include <string>

#include "ik/input_error.h"

namespace mocap {
namespace {

TEST(ParallelFor, RunsEveryIndexOnce) {
  for (int threads : {1, 2, 5, 200}) {
    std::vector<int> runs(100, 0);
    ParallelFor(100, threads, [&](int i) { ++runs[i]; });
    EXPECT_EQ(runs, std::vector<int>(100, 1)) << threads << " threads";
  }
  ParallelFor(0, 4, [](int) { FAIL() << "no index to run"; });
}

// An error inside the loop, on a worker thread or on the caller's, reaches the caller (it once
// ended the process through std::terminate).
TEST(ParallelFor, CarriesAnExceptionToTheCaller) {
  for (int thrower : {0, 1, 5}) {  // 0: the caller's thread; 1, 5: worker threads
    try {
      ParallelFor(8, 4, [&](int i) {
        if (i == thrower) throw InputError("sample " + std::to_string(i), "bad window");
      });
      ADD_FAILURE() << "no exception from index " << thrower;
    } catch (const InputError& e) {
      EXPECT_EQ(e.source(), "sample " + std::to_string(thrower));
    }
  }
}

TEST(ParallelFor, ReportsTheLowestFailingIndexWhateverTheScheduling) {
  for (int repeat = 0; repeat < 20; ++repeat) {
    try {
      ParallelFor(1000, 4, [](int i) {
        if (i % 7 == 3) throw std::runtime_error(std::to_string(i));
      });
      ADD_FAILURE() << "no exception";
    } catch (const std::runtime_error& e) {
      EXPECT_STREQ(e.what(), "3");
    }
  }
}

}  // namespace
}  // namespace mocap
