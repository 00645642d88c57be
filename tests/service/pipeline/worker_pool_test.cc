#include "service/pipeline/worker_pool.h"

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <mutex>
#include <set>
#include <thread>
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

TEST(WorkerPool, WakeBeforeRunOrWithoutOneLosesNoWork) {
  WorkerPool pool(2);
  std::mutex mutex;
  std::set<std::thread::id> threads;
  for (int run = 0; run < 300; ++run) {
    // Woken and run at once, woken and left (the threads give up spinning), or not woken.
    if (run % 3 != 2) pool.Wake();
    if (run % 50 == 1) {
      std::this_thread::sleep_for(std::chrono::nanoseconds(2 * WorkerPool::kSpinNs));
      pool.Wake();
      std::this_thread::sleep_for(std::chrono::nanoseconds(2 * WorkerPool::kSpinNs));
    }
    const int n = 1 + run % 5;
    std::vector<std::atomic<int>> hits(n);
    for (auto& h : hits) h = 0;
    pool.Run(n, [&](int i) {
      hits[i].fetch_add(1);
      if (run % 25 == 4) {  // n = 5, each long enough that the other thread takes some
        std::this_thread::sleep_for(std::chrono::milliseconds(2));
        std::lock_guard<std::mutex> lock(mutex);
        threads.insert(std::this_thread::get_id());
      }
    });
    for (int i = 0; i < n; ++i) ASSERT_EQ(hits[i].load(), 1) << "run " << run << " index " << i;
  }
  EXPECT_EQ(threads.size(), 2u);  // the caller and the worker both took part
}

TEST(WorkerPool, OneThreadRunsInTheCallersThreadInOrder) {
  WorkerPool pool(1);
  std::vector<int> order;
  pool.Run(4, [&](int i) { order.push_back(i); });
  EXPECT_EQ(order, (std::vector<int>{0, 1, 2, 3}));
}

}  // namespace
}  // namespace mocap
