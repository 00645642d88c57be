// A loop over [0, n) split across a few threads, for the trainer's sample making.
#pragma once

#include <algorithm>
#include <atomic>
#include <exception>
#include <thread>
#include <vector>

namespace mocap {

// Runs fn(i) for i in [0, n) on `threads` threads (the caller's among them); thread t takes
// i = t, t + threads, ... An exception thrown by fn reaches the caller once every thread has
// stopped: the one of the lowest index that threw, whatever the scheduling (indices above a
// failed one are skipped, those below still run).
template <typename Fn>
void ParallelFor(int n, int threads, Fn fn) {
  threads = std::max(1, std::min(threads, n));
  std::atomic<int> first_failed{n};
  std::vector<std::exception_ptr> errors(threads);
  std::vector<int> failed_at(threads, n);
  auto run = [&](int t) {
    for (int i = t; i < n && i < first_failed.load(); i += threads) {
      try {
        fn(i);
      } catch (...) {
        errors[t] = std::current_exception();
        failed_at[t] = i;
        int seen = first_failed.load();
        while (i < seen && !first_failed.compare_exchange_weak(seen, i)) {
        }
        return;
      }
    }
  };
  {
    // Joined on every way out, also when starting a thread fails.
    struct Pool {
      std::vector<std::thread> threads;
      ~Pool() {
        for (std::thread& th : threads) th.join();
      }
    } pool;
    pool.threads.reserve(threads - 1);
    for (int t = 1; t < threads; ++t) pool.threads.emplace_back(run, t);
    run(0);
  }
  const int first =
      static_cast<int>(std::min_element(failed_at.begin(), failed_at.end()) - failed_at.begin());
  if (errors[first]) std::rethrow_exception(errors[first]);
}

}  // namespace mocap
