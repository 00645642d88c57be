// A few threads kept for the processing thread's per-frame fan-out (several people: one IK
// solve per subject), so a frame does not pay for starting threads.
//
// Waking a sleeping thread takes tens of microseconds, a good part of a subject's solve. A
// caller that knows work is coming calls Wake() first (the processor does, before the
// frame's association): the threads then wait for it spinning, for at most kSpinNs, instead
// of asleep.
//
// Index i goes to thread i % threads() first (the caller is thread 0), so a subject is
// solved on the same core frame after frame and finds its solver's memory in that core's
// cache; a thread with none of its own left takes whatever no thread has begun.
#pragma once

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

namespace mocap {

class WorkerPool {
 public:
  static constexpr int64_t kSpinNs = 1'000'000;

  // `threads` in all, the caller's among them (1: no extra thread, Run calls fn in turn).
  explicit WorkerPool(int threads);
  ~WorkerPool();
  WorkerPool(const WorkerPool&) = delete;
  WorkerPool& operator=(const WorkerPool&) = delete;

  // Work is coming: the threads wake and wait for the next Run spinning (at most kSpinNs).
  void Wake();
  // Runs fn(i) for i in [0, n) and returns when all are done; the caller takes part. fn must
  // not throw (a programmer error: the pool terminates). Not reentrant: one Run at a time.
  void Run(int n, const std::function<void(int)>& fn);
  // Run in two halves, so that the caller can do other work while the threads begin: Start
  // hands out fn(i) for i in [0, n) (kept until Join) and returns at once; Join takes part in
  // what no thread has begun and returns when all are done. One Start at a time; no Run
  // between them. With one thread, everything runs in Join.
  void Start(int n, std::function<void(int)> fn);
  void Join();
  bool started() const { return started_; }
  int threads() const { return static_cast<int>(workers_.size()) + 1; }

 private:
  void Begin(int n, const std::function<void(int)>* fn);  // hands out fn(i), i in [0, n)
  void Work(int lane);
  void Take(int lane);  // runs indices, lane's own first, until none is left
  int Claim(int lane);  // an index nobody has begun (under mutex_), or -1

  std::vector<std::thread> workers_;
  std::mutex mutex_;
  std::condition_variable start_, done_;
  const std::function<void(int)>* fn_ = nullptr;
  std::function<void(int)> task_;  // Start's
  bool started_ = false;           // the caller's: between Start and Join
  int n_ = 0, finished_ = 0;
  std::vector<char> begun_;  // per index of the current Run
  std::atomic<uint64_t> generation_{0};  // one per Run
  uint64_t wakes_ = 0;                    // one per Wake
  std::atomic<bool> stop_{false};
};

}  // namespace mocap
