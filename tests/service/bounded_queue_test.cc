#include "service/bounded_queue.h"

#include <gtest/gtest.h>

#include <vector>

#include <thread>

namespace mocap {
namespace {

TEST(BoundedQueue, DropOldestKeepsTheNewestAndCounts) {
  BoundedQueue<int> queue(3, FullPolicy::kDropOldest);
  for (int i = 0; i < 3; ++i) EXPECT_FALSE(queue.Push(i).has_value());
  const std::optional<int> dropped = queue.Push(3);
  ASSERT_TRUE(dropped.has_value());
  EXPECT_EQ(*dropped, 0);
  EXPECT_EQ(queue.Push(4).value(), 1);
  EXPECT_EQ(queue.drops(), 2u);
  EXPECT_EQ(queue.size(), 3u);
  EXPECT_EQ(queue.TryPop().value(), 2);
  EXPECT_EQ(queue.TryPop().value(), 3);
  EXPECT_EQ(queue.TryPop().value(), 4);
  EXPECT_FALSE(queue.TryPop().has_value());
}

TEST(BoundedQueue, WhatADroppedElementCarriesCanGoOnWithTheNextOldest) {
  BoundedQueue<std::vector<int>> queue(2, FullPolicy::kDropOldest);
  auto carry = [](std::vector<int>& dropped, std::vector<int>& next) {
    next.insert(next.begin(), dropped.begin(), dropped.end());
  };
  auto none = [](std::vector<int>&) {};
  EXPECT_FALSE(queue.Push({1}, none, carry).has_value());
  EXPECT_FALSE(queue.Push({2}, none, carry).has_value());
  EXPECT_EQ(queue.Push({3}, none, carry).value(), (std::vector<int>{1}));
  // {1} went, and what it carried is now at the front of {2}, the oldest left.
  EXPECT_EQ(queue.TryPop().value(), (std::vector<int>{1, 2}));
  EXPECT_EQ(queue.TryPop().value(), (std::vector<int>{3}));
  // A queue of one: the element pushed is the next.
  BoundedQueue<std::vector<int>> one(1, FullPolicy::kDropOldest);
  one.Push({7}, none, carry);
  EXPECT_EQ(one.Push({8}, none, carry).value(), (std::vector<int>{7}));
  EXPECT_EQ(one.TryPop().value(), (std::vector<int>{7, 8}));
}

TEST(BoundedQueue, BlockingPushWaitsForRoomAndLosesNothing) {
  BoundedQueue<int> queue(2, FullPolicy::kBlock);
  std::thread producer([&] {
    for (int i = 0; i < 1000; ++i) EXPECT_FALSE(queue.Push(i).has_value());
    queue.Close();
  });
  int expected = 0;
  while (auto v = queue.Pop(std::chrono::seconds(10))) EXPECT_EQ(*v, expected++);
  producer.join();
  EXPECT_EQ(expected, 1000);
  EXPECT_EQ(queue.drops(), 0u);
}

TEST(BoundedQueue, CloseWakesAWaitingConsumerAndRefusesPushes) {
  BoundedQueue<int> queue(2, FullPolicy::kDropOldest);
  std::thread closer([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
    queue.Close();
  });
  EXPECT_FALSE(queue.Pop(std::chrono::seconds(30)).has_value());
  closer.join();
  EXPECT_EQ(queue.Push(7).value(), 7);  // handed back, not queued
  EXPECT_EQ(queue.size(), 0u);
}

TEST(BoundedQueue, NotifierBecomesReadableOnPush) {
  BoundedQueue<int> queue(2, FullPolicy::kDropOldest);
  queue.Push(1);
  uint64_t value = 0;
  ASSERT_EQ(read(queue.notifier().fd(), &value, sizeof(value)),
            static_cast<ssize_t>(sizeof(value)));
  EXPECT_GE(value, 1u);
}

TEST(ObjectPool, RecyclesReleasedObjects) {
  ObjectPool<std::vector<int>> pool;
  auto a = pool.Acquire();
  a->assign(100, 1);
  std::vector<int>* raw = a.get();
  pool.Release(std::move(a));
  auto b = pool.Acquire();
  EXPECT_EQ(b.get(), raw);
  EXPECT_EQ(b->size(), 100u);  // the caller resets what it needs; capacity is kept
}

}  // namespace
}  // namespace mocap
