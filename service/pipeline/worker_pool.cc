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

int WorkerPool::Claim(int lane) {
  const int lanes = threads();
  for (int i = lane; i < n_; i += lanes)
    if (!begun_[i]) return i;
  for (int i = 0; i < n_; ++i)
    if (!begun_[i]) return i;
  return -1;
}

void WorkerPool::Take(int lane) {
  std::unique_lock<std::mutex> lock(mutex_);
  for (int i = Claim(lane); i >= 0; i = Claim(lane)) {
    begun_[i] = 1;
    const std::function<void(int)>* fn = fn_;
    lock.unlock();
    (*fn)(i);
    lock.lock();
    if (++finished_ == n_) done_.notify_all();
  }
}

void WorkerPool::Work(int lane) {
  uint64_t seen = 0, woken = 0;
  for (;;) {
    {
      std::unique_lock<std::mutex> lock(mutex_);
      start_.wait(lock, [&] { return stop_ || generation_ != seen || wakes_ != woken; });
      if (stop_) return;
      woken = wakes_;
    }
    // Woken ahead of a Run: wait for it spinning, for a while.
    const int64_t until = NowNs() + kSpinNs;
    while (generation_.load(std::memory_order_acquire) == seen && !stop_ && NowNs() < until) {
    }
    const uint64_t generation = generation_.load(std::memory_order_acquire);
    if (generation == seen) continue;
    seen = generation;
    Take(lane);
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
  task_ = std::move(fn);
  Begin(n, &task_);
}

void WorkerPool::Begin(int n, const std::function<void(int)>* fn) {
  MOCAP_CHECK(!started_);
  started_ = true;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    fn_ = fn;
    n_ = n;
    begun_.assign(n, 0);
    finished_ = 0;
    generation_.fetch_add(1, std::memory_order_release);
  }
  start_.notify_all();
}

void WorkerPool::Join() {
  if (!started_) return;
  started_ = false;
  Take(0);
  std::unique_lock<std::mutex> lock(mutex_);
  done_.wait(lock, [&] { return finished_ == n_; });
  fn_ = nullptr;
  n_ = 0;
  task_ = nullptr;
}

}  // namespace mocap
