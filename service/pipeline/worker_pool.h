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
//
// A batch may be queued behind the one started (StartNext), each of its indices behind one of
// the first batch's: a thread with nothing left of the first begins those whose own is done,
// instead of waiting while the last of the first batch runs (the next set's solve of a
// subject once its solve of this set is done).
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
  // Between Start and Join: queues fn(i) for i in [0, n) as the next batch, index i to begin
  // once index after[i] of the started batch is done (at once where after[i] < 0; with none
  // started, the same as Start, and every after[i] < 0). The threads begin them as they run
  // out of the started batch's, and so does Join while it waits for the last of those; Join
  // returns once the started batch is done, and the next batch is then the started one, for
  // the next Join. One at a time.
  void StartNext(int n, std::function<void(int)> fn, std::vector<int> after);
  void Join();
  bool started() const { return started_; }
  int threads() const { return static_cast<int>(workers_.size()) + 1; }

 private:
  struct Batch {
    const std::function<void(int)>* fn = nullptr;
    std::function<void(int)> task;  // Start's and StartNext's own copy
    int n = 0, finished = 0;
    std::vector<char> begun, done;  // per index
    std::vector<int> after;         // the next batch's: the started batch's index it waits for
  };

  void Begin(int n, const std::function<void(int)>* fn);  // hands out fn(i), i in [0, n)
  void Work(int lane);
  // Runs indices, lane's own first, until none is left: the started batch's, then those of
  // the next batch that may begin; `join` (Join's caller), only until the started batch is
  // done. True when some of the next batch's wait.
  bool Take(int lane, bool join);
  // Under mutex_: an index nobody has begun that may begin, of batches_[*batch] (the started
  // batch's first, lane's own first); false when there is none.
  bool Claim(int lane, int* batch, int* index) const;
  bool NextWaiting() const;  // under mutex_: an index of the next batch nobody has begun

  std::vector<std::thread> workers_;
  std::mutex mutex_;
  std::condition_variable start_, done_;
  Batch batches_[2];  // the started one, batches_[current_], and the next
  int current_ = 0;
  bool started_ = false;  // the caller's: between Start and the Join that finishes every batch
  // One per batch handed out and per index of the started batch done while a next one waits.
  std::atomic<uint64_t> generation_{0};
  uint64_t wakes_ = 0;                    // one per Wake
  std::atomic<bool> stop_{false};
};

}  // namespace mocap
