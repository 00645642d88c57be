// A bounded multi-producer multi-consumer queue. When full, Push either drops the oldest
// element (live input: fresh data wins, memory stays bounded) or waits for room (offline
// replay: nothing may be lost). Dropped elements are handed back to the caller so they can
// be recycled, and counted.
#pragma once

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <memory>
#include <mutex>
#include <optional>
#include <vector>

#include "ik/input_error.h"
#include "service/clock.h"
#include "service/output/notifier.h"

namespace mocap {

enum class FullPolicy { kDropOldest, kBlock };

template <typename T>
class BoundedQueue {
 public:
  BoundedQueue(size_t capacity, FullPolicy policy) : capacity_(capacity), policy_(policy) {
    MOCAP_CHECK(capacity > 0);
  }

  // Adds `value`. With kDropOldest a full queue gives up its oldest element, returned here;
  // with kBlock the call waits for room (or returns `value` back once Close() was called).
  std::optional<T> Push(T value) {
    return Push(std::move(value), [](T&) {});
  }

  // Push that calls `under_lock(value)` while holding the queue's lock, just before the value
  // goes in (e.g. to stamp it with the time): pops see values in that order, and a consumer
  // that found the queue empty at time t (Pop's empty_at_ns) knows later values come after t.
  template <typename F>
  std::optional<T> Push(T value, F&& under_lock) {
    return Push(std::move(value), std::forward<F>(under_lock), [](T&, T&) {});
  }

  // As above; with kDropOldest, `on_drop(dropped, next)` is called under the lock when the
  // oldest element goes, `next` the element that is now oldest (or `value` when it is the only
  // one): what the dropped element must not lose can go on with it.
  template <typename F, typename D>
  std::optional<T> Push(T value, F&& under_lock, D&& on_drop) {
    std::optional<T> dropped;
    {
      std::unique_lock<std::mutex> lock(mutex_);
      if (closed_) return std::optional<T>(std::move(value));
      if (items_.size() >= capacity_) {
        if (policy_ == FullPolicy::kDropOldest) {
          dropped.emplace(std::move(items_.front()));
          items_.pop_front();
          ++drops_;
          on_drop(*dropped, items_.empty() ? value : items_.front());
        } else {
          not_full_.wait(lock, [&] { return items_.size() < capacity_ || closed_; });
          if (closed_) return std::optional<T>(std::move(value));
        }
      }
      under_lock(value);
      items_.push_back(std::move(value));
    }
    not_empty_.notify_one();
    notifier_.Notify();
    return dropped;
  }

  // Waits up to `timeout` for an element; empty when none came or the queue is closed and empty.
  std::optional<T> Pop(std::chrono::nanoseconds timeout) { return Pop(timeout, nullptr); }

  // As Pop; when it returns empty, *empty_at_ns (if given) is the monotonic time at which the
  // queue was seen empty, read under the lock.
  std::optional<T> Pop(std::chrono::nanoseconds timeout, int64_t* empty_at_ns) {
    std::unique_lock<std::mutex> lock(mutex_);
    not_empty_.wait_for(lock, timeout, [&] { return !items_.empty() || closed_; });
    if (items_.empty()) {
      if (empty_at_ns) *empty_at_ns = MonotonicNs();
      return std::nullopt;
    }
    return TakeFront(lock);
  }

  std::optional<T> TryPop() {
    std::unique_lock<std::mutex> lock(mutex_);
    return TakeFront(lock);
  }

  // Wakes every waiter; later pushes are refused, pops drain what is left.
  void Close() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      closed_ = true;
    }
    not_empty_.notify_all();
    not_full_.notify_all();
    notifier_.Notify();
  }

  // Accepts pushes again after Close() (what was left in the queue stays).
  void Reopen() {
    std::lock_guard<std::mutex> lock(mutex_);
    closed_ = false;
  }

  bool closed() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return closed_;
  }
  size_t size() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return items_.size();
  }
  uint64_t drops() const {
    std::lock_guard<std::mutex> lock(mutex_);
    return drops_;
  }
  size_t capacity() const { return capacity_; }
  // A file descriptor that polls readable after a Push (for zmq::poll); reset by Drain().
  Notifier& notifier() { return notifier_; }

 private:
  std::optional<T> TakeFront(std::unique_lock<std::mutex>&) {
    if (items_.empty()) return std::nullopt;
    std::optional<T> value(std::move(items_.front()));
    items_.pop_front();
    not_full_.notify_one();
    return value;
  }

  const size_t capacity_;
  const FullPolicy policy_;
  mutable std::mutex mutex_;
  std::condition_variable not_empty_;
  std::condition_variable not_full_;
  std::deque<T> items_;
  uint64_t drops_ = 0;
  bool closed_ = false;
  Notifier notifier_;
};

}  // namespace mocap

namespace mocap {

// A free list of reusable objects, so per-frame buffers are allocated once and recycled
// between threads instead of per frame. Thread-safe.
template <typename T>
class ObjectPool {
 public:
  std::unique_ptr<T> Acquire() {
    {
      std::lock_guard<std::mutex> lock(mutex_);
      if (!free_.empty()) {
        std::unique_ptr<T> item = std::move(free_.back());
        free_.pop_back();
        return item;
      }
    }
    return std::make_unique<T>();
  }
  void Release(std::unique_ptr<T> item) {
    if (!item) return;
    std::lock_guard<std::mutex> lock(mutex_);
    free_.push_back(std::move(item));
  }

 private:
  std::mutex mutex_;
  std::vector<std::unique_ptr<T>> free_;
};

}  // namespace mocap
