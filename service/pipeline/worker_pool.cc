#include "service/pipeline/worker_pool.h"

#include <algorithm>
#include <chrono>

#include "ik/input_error.h"

namespace mocap {
namespace {

int64_t NowNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

}  // namespace

WorkerPool::WorkerPool(int threads) {
  for (int t = 1; t < std::max(1, threads); ++t) workers_.emplace_back([this, t] { Work(t); });
}

WorkerPool::~WorkerPool() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_ = true;
  }
  start_.notify_all();
  for (std::thread& t : workers_) t.join();
}

bool WorkerPool::Claim(int lane, int* batch, int* index) const {
  const int lanes = threads();
  const Batch& started = batches_[current_];
  for (const int b : {current_, 1 - current_}) {
    const Batch& on = batches_[b];
    const auto may_begin = [&](int i) {
      return !on.begun[i] && (b == current_ || on.after[i] < 0 || started.done[on.after[i]]);
    };
    for (int pass = 0; pass < 2; ++pass) {
      for (int i = pass == 0 ? lane : 0; i < on.n; i += pass == 0 ? lanes : 1) {
        if (!may_begin(i)) continue;
        *batch = b;
        *index = i;
        return true;
      }
    }
  }
  return false;
}

bool WorkerPool::NextWaiting() const {
  const Batch& next = batches_[1 - current_];
  for (int i = 0; i < next.n; ++i)
    if (!next.begun[i]) return true;
  return false;
}

bool WorkerPool::Take(int lane, bool join) {
  std::unique_lock<std::mutex> lock(mutex_);
  int b, i;
  const Batch& started = batches_[current_];  // Join's caller: it stays the started one
  while ((!join || started.finished < started.n) && Claim(lane, &b, &i)) {
    Batch& batch = batches_[b];
    batch.begun[i] = 1;
    const std::function<void(int)>* fn = batch.fn;
    lock.unlock();
    (*fn)(i);
    lock.lock();
    // The batch may have been promoted meanwhile (taken from the next, it is the started one
    // once the other is done): what counts is what it is now.
    batch.done[i] = 1;
    ++batch.finished;
    if (b != current_) continue;
    if (batch.finished == batch.n) done_.notify_all();
    if (NextWaiting()) {  // this index may be one the next batch waits for
      generation_.fetch_add(1, std::memory_order_release);
      start_.notify_all();
    }
  }
  return NextWaiting();
}

void WorkerPool::Work(int lane) {
  uint64_t seen = 0, woken = 0;
  bool waiting = false;  // some of the next batch wait for indices still running: spin
  for (;;) {
    if (!waiting) {
      std::unique_lock<std::mutex> lock(mutex_);
      start_.wait(lock, [&] { return stop_ || generation_ != seen || wakes_ != woken; });
      if (stop_) return;
      woken = wakes_;
    }
    // Woken ahead of a Run, or work to come: wait for it spinning, for a while.
    const int64_t until = NowNs() + kSpinNs;
    while (generation_.load(std::memory_order_acquire) == seen && !stop_ && NowNs() < until) {
    }
    waiting = false;
    const uint64_t generation = generation_.load(std::memory_order_acquire);
    if (generation == seen) continue;
    seen = generation;
    waiting = Take(lane, /*join=*/false);
  }
}

void WorkerPool::Wake() {
  if (workers_.empty()) return;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    ++wakes_;
  }
  start_.notify_all();
}

void WorkerPool::Run(int n, const std::function<void(int)>& fn) {
  if (n <= 0) return;
  if (workers_.empty() || n == 1) {
    for (int i = 0; i < n; ++i) fn(i);
    return;
  }
  Begin(n, &fn);  // the caller's fn outlives the Run: no copy
  Join();
}

void WorkerPool::Start(int n, std::function<void(int)> fn) {
  if (n <= 0) return;
  Batch& batch = batches_[current_];
  batch.task = std::move(fn);
  Begin(n, &batch.task);
}

void WorkerPool::Begin(int n, const std::function<void(int)>* fn) {
  MOCAP_CHECK(!started_);
  started_ = true;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    Batch& batch = batches_[current_];
    batch.fn = fn;
    batch.n = n;
    batch.finished = 0;
    batch.begun.assign(n, 0);
    batch.done.assign(n, 0);
    generation_.fetch_add(1, std::memory_order_release);
  }
  start_.notify_all();
}

void WorkerPool::StartNext(int n, std::function<void(int)> fn, std::vector<int> after) {
  MOCAP_CHECK(static_cast<int>(after.size()) == n);
  if (n <= 0) return;
  if (!started_) {  // nothing to wait for
    for (int a : after) MOCAP_CHECK(a < 0);
    Start(n, std::move(fn));
    return;
  }
  {
    std::lock_guard<std::mutex> lock(mutex_);
    const Batch& started = batches_[current_];
    Batch& next = batches_[1 - current_];
    MOCAP_CHECK(next.n == 0);
    for (int a : after) MOCAP_CHECK(a < started.n);
    next.task = std::move(fn);
    next.fn = &next.task;
    next.n = n;
    next.finished = 0;
    next.begun.assign(n, 0);
    next.done.assign(n, 0);
    next.after = std::move(after);
    generation_.fetch_add(1, std::memory_order_release);
  }
  start_.notify_all();
}

void WorkerPool::Join() {
  if (!started_) return;
  Take(0, /*join=*/true);
  std::unique_lock<std::mutex> lock(mutex_);
  Batch& batch = batches_[current_];
  done_.wait(lock, [&] { return batch.finished == batch.n; });
  // Done: nobody runs its task any more.
  batch.fn = nullptr;
  batch.n = 0;
  batch.task = nullptr;
  Batch& next = batches_[1 - current_];
  if (next.n == 0) {
    started_ = false;
    return;
  }
  current_ = 1 - current_;  // the next batch is the started one, its indices free to begin
  next.after.clear();
}

}  // namespace mocap
