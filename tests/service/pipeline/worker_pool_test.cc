#include "service/pipeline/worker_pool.h"

#include <gtest/gtest.h>

#include <atomic>
#include <vector>

namespace mocap {
namespace {

TEST(WorkerPool, RunsEveryIndexOnceRunAfterRun) {
  WorkerPool pool(3);
  EXPECT_EQ(pool.threads(), 3);
  for (int run = 0; run < 500; ++run) {
    const int n = run % 7;
    std::vector<std::atomic<int>> hits(n);
    for (auto& h : hits) h = 0;
    pool.Run(n, [&](int i) { hits[i].fetch_add(1); });
    // Run returns only when all are done: every count is final here.
    for (int i = 0; i < n; ++i) ASSERT_EQ(hits[i].load(), 1) << "run " << run << " index " << i;
  }
}

TEST(WorkerPool, OneThreadRunsInTheCallersThreadInOrder) {
  WorkerPool pool(1);
  std::vector<int> order;
  pool.Run(4, [&](int i) { order.push_back(i); });
  EXPECT_EQ(order, (std::vector<int>{0, 1, 2, 3}));
}

}  // namespace
}  // namespace mocap
