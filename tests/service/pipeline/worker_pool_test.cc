#include "service/pipeline/worker_pool.h"

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <mutex>
#include <random>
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

// Index i belongs to thread i % threads(): a subject's solver memory stays in one core's cache.
// The waits make the order certain: index 0 (the caller's) holds the caller until index 1 is
// done, so only the worker can run 1; index 3 holds the worker until index 2 has begun. A pool
// that hands indices out in order gives 2 to the worker, free once 1 is done.
TEST(WorkerPool, EachIndexRunsOnItsOwnThreadRunAfterRun) {
  WorkerPool pool(2);
  const std::thread::id caller = std::this_thread::get_id();
  for (int run = 0; run < 50; ++run) {
    std::vector<std::thread::id> ran(4);
    std::atomic<bool> one_done{false}, two_begun{false};
    auto wait_for = [](const std::atomic<bool>& flag) {
      const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(30);
      while (!flag && std::chrono::steady_clock::now() < until) std::this_thread::yield();
    };
    pool.Run(4, [&](int i) {
      ran[i] = std::this_thread::get_id();
      if (i == 0) wait_for(one_done);
      if (i == 2) two_begun = true;
      if (i == 3) wait_for(two_begun);
      if (i == 1) one_done = true;
    });
    ASSERT_EQ(ran[0], caller) << "run " << run;
    ASSERT_EQ(ran[2], caller) << "run " << run;
    ASSERT_NE(ran[1], caller) << "run " << run;
    ASSERT_EQ(ran[3], ran[1]) << "run " << run;
  }
}

// Start returns while the threads work: the caller's own work (here: waiting until the
// worker has begun index 1, which only a thread can do before Join) runs beside them, and
// Join takes part in what is left. The task outlives the caller's lambda (kept by value).
TEST(WorkerPool, StartReturnsWhileTheThreadsWorkAndJoinFinishesEveryIndex) {
  WorkerPool pool(2);
  const std::thread::id caller = std::this_thread::get_id();
  for (int run = 0; run < 100; ++run) {
    const int n = 2 + run % 4;
    std::vector<std::atomic<int>> hits(n);
    for (auto& h : hits) h = 0;
    std::atomic<bool> worker_began{false};
    std::vector<std::thread::id> ran(n);
    {
      auto task = [&hits, &ran, &worker_began, caller](int i) {
        ran[i] = std::this_thread::get_id();
        if (ran[i] != caller) worker_began = true;
        hits[i].fetch_add(1);
      };
      pool.Start(n, task);
    }
    EXPECT_TRUE(pool.started());
    const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(30);
    while (!worker_began && std::chrono::steady_clock::now() < until) std::this_thread::yield();
    ASSERT_TRUE(worker_began) << "run " << run;
    pool.Join();
    EXPECT_FALSE(pool.started());
    for (int i = 0; i < n; ++i) ASSERT_EQ(hits[i].load(), 1) << "run " << run << " index " << i;
  }
  pool.Join();  // nothing started: returns
}

TEST(WorkerPool, OneThreadStartsNothingBeforeJoin) {
  WorkerPool pool(1);
  std::vector<int> order;
  pool.Start(3, [&](int i) { order.push_back(i); });
  EXPECT_TRUE(order.empty());
  pool.Join();
  EXPECT_EQ(order, (std::vector<int>{0, 1, 2}));
}

TEST(WorkerPool, OneThreadRunsInTheCallersThreadInOrder) {
  WorkerPool pool(1);
  std::vector<int> order;
  pool.Run(4, [&](int i) { order.push_back(i); });
  EXPECT_EQ(order, (std::vector<int>{0, 1, 2, 3}));
}

// Waits (up to 30 s) until `flag` is set.
void WaitFor(const std::atomic<bool>& flag) {
  const auto until = std::chrono::steady_clock::now() + std::chrono::seconds(30);
  while (!flag && std::chrono::steady_clock::now() < until) std::this_thread::yield();
}

// The worker, done with the started batch's index 1, begins the next batch's index 1 (queued
// behind it) while the caller still runs index 0, which waits for that: a pool whose threads
// wait for the whole started batch would hold index 0 until the wait times out. Index 1 waits
// for index 0 to begin, so that only the caller runs it.
TEST(WorkerPool, TheNextBatchBeginsWhileTheStartedOnesLastIndexRuns) {
  WorkerPool pool(2);
  const std::thread::id caller = std::this_thread::get_id();
  for (int run = 0; run < 50; ++run) {
    std::atomic<bool> zero_begun{false}, next_one_begun{false}, started_done[2] = {false, false};
    std::atomic<bool> early{false};
    std::vector<std::thread::id> ran(2), next_ran(2);
    pool.Start(2, [&](int i) {
      ran[i] = std::this_thread::get_id();
      if (i == 0) {
        zero_begun = true;
        WaitFor(next_one_begun);
      } else {
        WaitFor(zero_begun);
      }
      started_done[i] = true;
    });
    pool.StartNext(2,
                   [&](int i) {
                     if (!started_done[i]) early = true;
                     next_ran[i] = std::this_thread::get_id();
                     if (i == 1) next_one_begun = true;
                   },
                   {0, 1});
    pool.Join();
    ASSERT_TRUE(next_one_begun) << "run " << run;
    EXPECT_EQ(ran[0], caller) << "run " << run;
    EXPECT_NE(next_ran[1], caller) << "run " << run;
    EXPECT_TRUE(pool.started());  // the next batch, now the started one
    pool.Join();
    EXPECT_FALSE(pool.started());
    EXPECT_FALSE(early) << "run " << run;
  }
}

// Join, with nothing of the started batch left to begin and its last index still running,
// takes the next batch's instead of waiting: here the worker's index 1 waits until the next
// batch's index 0 (behind the caller's index 0) has begun, which only the caller can do (its
// index 0 waits until the worker holds index 1).
TEST(WorkerPool, JoinTakesTheNextBatchWhileTheStartedOnesLastIndexRuns) {
  WorkerPool pool(2);
  const std::thread::id caller = std::this_thread::get_id();
  for (int run = 0; run < 50; ++run) {
    std::atomic<bool> one_begun{false}, next_zero_begun{false};
    std::thread::id next_ran;
    pool.Start(2, [&](int i) {
      if (i == 0) WaitFor(one_begun);
      if (i == 1) {
        one_begun = true;
        WaitFor(next_zero_begun);
      }
    });
    pool.StartNext(1,
                   [&](int) {
                     next_ran = std::this_thread::get_id();
                     next_zero_begun = true;
                   },
                   {0});
    pool.Join();
    ASSERT_TRUE(next_zero_begun) << "run " << run;
    EXPECT_EQ(next_ran, caller) << "run " << run;
    pool.Join();
    EXPECT_FALSE(pool.started());
  }
}

TEST(WorkerPool, EachIndexOfTheNextBatchBeginsAfterItsOwnOnceAndOnlyOnce) {
  WorkerPool pool(3);
  std::mt19937 rng(5);
  for (int run = 0; run < 300; ++run) {
    const int n = 1 + static_cast<int>(rng() % 5), m = 1 + static_cast<int>(rng() % 5);
    std::vector<int> after(m);
    for (int& a : after) a = static_cast<int>(rng() % (n + 1)) - 1;
    std::vector<std::atomic<int>> hits(n), next_hits(m);
    for (auto& h : hits) h = 0;
    for (auto& h : next_hits) h = 0;
    std::atomic<bool> early{false};
    if (run % 2 == 0) pool.Wake();
    pool.Start(n, [&](int i) {
      if (i % 2 == 1) std::this_thread::sleep_for(std::chrono::microseconds(50 * (run % 4)));
      hits[i].fetch_add(1);
    });
    pool.StartNext(
        m,
        [&](int j) {
          if (after[j] >= 0 && hits[after[j]].load() != 1) early = true;
          next_hits[j].fetch_add(1);
        },
        after);
    pool.Join();
    for (int i = 0; i < n; ++i) ASSERT_EQ(hits[i].load(), 1) << "run " << run << " index " << i;
    pool.Join();
    for (int j = 0; j < m; ++j) ASSERT_EQ(next_hits[j].load(), 1) << "run " << run << " next " << j;
    ASSERT_FALSE(early) << "run " << run;
    EXPECT_FALSE(pool.started());
  }
}

TEST(WorkerPool, OneThreadRunsTheNextBatchInTheJoinAfter) {
  WorkerPool pool(1);
  std::vector<int> order;
  pool.Start(2, [&](int i) { order.push_back(i); });
  pool.StartNext(2, [&](int i) { order.push_back(10 + i); }, {1, -1});
  EXPECT_TRUE(order.empty());
  pool.Join();
  EXPECT_EQ(order, (std::vector<int>{0, 1}));
  pool.Join();
  EXPECT_EQ(order, (std::vector<int>{0, 1, 10, 11}));
  // With nothing started, a next batch is a started one.
  pool.StartNext(1, [&](int) { order.push_back(20); }, {-1});
  EXPECT_TRUE(pool.started());
  pool.Join();
  EXPECT_EQ(order.back(), 20);
  EXPECT_FALSE(pool.started());
}

}  // namespace
}  // namespace mocap
