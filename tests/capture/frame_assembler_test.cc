#include "capture/frame_assembler.h"

#include <gtest/gtest.h>

#include <set>

#include "ik/input_error.h"

namespace mocap {
namespace {

constexpr int64_t kPeriod = 10'000;  // ns, to keep numbers readable

CameraFrame2D View(int camera, int64_t frame, int64_t capture_ns = -1) {
  CameraFrame2D f;
  f.camera = camera;
  f.frame_number = frame;
  f.capture_time_ns = capture_ns >= 0 ? capture_ns : frame * kPeriod;
  f.Resize(&Halpe26(), 1);
  f.person(0)[0] = Keypoint2D{static_cast<float>(camera), static_cast<float>(frame), 1.0f};
  return f;
}

FrameAssemblerConfig Config(int cameras, AssemblyMode mode = AssemblyMode::kFrameNumber) {
  FrameAssemblerConfig c;
  c.num_cameras = cameras;
  c.mode = mode;
  c.frame_period_ns = kPeriod;
  return c;
}

TEST(FrameAssembler, EmitsAsSoonAsEveryCameraArrived) {
  FrameAssembler a(Config(3));
  FrameSet set;
  EXPECT_EQ(a.Push(View(0, 5), 100), PushResult::kAccepted);
  EXPECT_EQ(a.Push(View(2, 5), 110), PushResult::kAccepted);
  EXPECT_FALSE(a.Pop(120, &set));
  EXPECT_EQ(a.NextDeadline(), 100 + 15'000);
  EXPECT_EQ(a.Push(View(1, 5), 130), PushResult::kAccepted);
  ASSERT_TRUE(a.Pop(130, &set));
  EXPECT_EQ(set.frame_number, 5);
  EXPECT_TRUE(set.complete());
  EXPECT_EQ(set.first_arrival_ns, 100);
  EXPECT_EQ(set.capture_time_ns, 5 * kPeriod);
  for (int c = 0; c < 3; ++c) {
    EXPECT_TRUE(set.present[c]);
    EXPECT_EQ(set.views[c].camera, c);
    EXPECT_EQ(set.views[c].person(0)[0].x, static_cast<float>(c));
  }
  EXPECT_FALSE(a.Pop(130, &set));
  EXPECT_EQ(a.stats().sets_complete, 1u);
  EXPECT_EQ(a.num_pending(), 0);
}

TEST(FrameAssembler, TimesOutAfterOneAndAHalfPeriodsWithWhatItHas) {
  FrameAssembler a(Config(3));
  FrameSet set;
  a.Push(View(0, 1), 1000);
  a.Push(View(1, 1), 2000);
  EXPECT_FALSE(a.Pop(1000 + 14'999, &set));
  ASSERT_TRUE(a.Pop(1000 + 15'000, &set));
  EXPECT_EQ(set.num_present, 2);
  EXPECT_FALSE(set.complete());
  EXPECT_FALSE(set.present[2]);
  EXPECT_EQ(a.stats().sets_partial, 1u);
  EXPECT_EQ(a.stats().missing, 1u);
  EXPECT_EQ(a.stats().missing_per_camera, (std::vector<uint64_t>{0, 0, 1}));
}

TEST(FrameAssembler, LateFramesAreDroppedAndCounted) {
  FrameAssembler a(Config(2));
  FrameSet set;
  a.Push(View(0, 1), 0);
  ASSERT_TRUE(a.Pop(20'000, &set));  // timed out without camera 1
  EXPECT_EQ(a.Push(View(1, 1), 21'000), PushResult::kLate);
  EXPECT_EQ(a.Push(View(1, 0), 21'000), PushResult::kLate);  // even older
  EXPECT_EQ(a.stats().late, 2u);
  EXPECT_EQ(a.num_pending(), 0);
}

TEST(FrameAssembler, DuplicatesAreDroppedAndCounted) {
  FrameAssembler a(Config(2));
  FrameSet set;
  EXPECT_EQ(a.Push(View(0, 3), 0), PushResult::kAccepted);
  CameraFrame2D again = View(0, 3);
  again.person(0)[0].x = 99.0f;
  EXPECT_EQ(a.Push(again, 10), PushResult::kDuplicate);
  a.Push(View(1, 3), 20);
  ASSERT_TRUE(a.Pop(20, &set));
  EXPECT_EQ(set.views[0].person(0)[0].x, 0.0f);  // the first one kept
  EXPECT_EQ(a.stats().duplicate, 1u);
}

TEST(FrameAssembler, OutOfOrderFramesAreKeptAndCounted) {
  FrameAssembler a(Config(2));
  FrameSet set;
  // Camera 0 delivers frame 11 before frame 10; both sets still pending.
  EXPECT_EQ(a.Push(View(0, 11), 0), PushResult::kAccepted);
  EXPECT_EQ(a.Push(View(0, 10), 10), PushResult::kOutOfOrder);
  EXPECT_EQ(a.Push(View(1, 10), 20), PushResult::kAccepted);
  EXPECT_EQ(a.Push(View(1, 11), 30), PushResult::kAccepted);
  ASSERT_TRUE(a.Pop(30, &set));
  EXPECT_EQ(set.frame_number, 10);
  EXPECT_TRUE(set.complete());
  ASSERT_TRUE(a.Pop(30, &set));
  EXPECT_EQ(set.frame_number, 11);
  EXPECT_TRUE(set.complete());
  EXPECT_EQ(a.stats().out_of_order, 1u);
}

TEST(FrameAssembler, SetsGoOutInOrderEvenWhenANewerOneIsComplete) {
  FrameAssembler a(Config(2));
  FrameSet set;
  a.Push(View(0, 1), 0);  // frame 1 waits for camera 1 (which dropped it)
  a.Push(View(0, 2), 10'000);
  a.Push(View(1, 2), 10'000);  // frame 2 complete
  EXPECT_FALSE(a.Pop(10'000, &set));
  EXPECT_EQ(a.NextDeadline(), 15'000);
  ASSERT_TRUE(a.Pop(15'000, &set));
  EXPECT_EQ(set.frame_number, 1);
  EXPECT_EQ(set.num_present, 1);
  ASSERT_TRUE(a.Pop(15'000, &set));
  EXPECT_EQ(set.frame_number, 2);
  EXPECT_TRUE(set.complete());
}

TEST(FrameAssembler, MemoryIsBoundedByMaxPending) {
  FrameAssemblerConfig config = Config(2);
  config.max_pending = 4;
  FrameAssembler a(config);
  FrameSet set;
  for (int f = 0; f < 4; ++f) EXPECT_EQ(a.Push(View(0, f), 0), PushResult::kAccepted);
  EXPECT_EQ(a.Push(View(0, 4), 0), PushResult::kOverflow);
  EXPECT_EQ(a.stats().overflow, 1u);
  EXPECT_EQ(a.num_pending(), 4);
  // Full: the oldest goes out without waiting for its timeout.
  ASSERT_TRUE(a.Pop(0, &set));
  EXPECT_EQ(set.frame_number, 0);
  EXPECT_FALSE(a.Pop(0, &set));
  EXPECT_EQ(a.Push(View(0, 4), 0), PushResult::kAccepted);
}

TEST(FrameAssembler, BuffersCirculateWithoutReallocation) {
  FrameAssembler a(Config(2));
  FrameSet set;
  // Warm up: every slot and the caller's set have held a frame.
  for (int f = 0; f < 40; ++f) {
    a.Push(View(0, f), f * kPeriod);
    a.Push(View(1, f), f * kPeriod);
    ASSERT_TRUE(a.Pop(f * kPeriod, &set));
  }
  const Keypoint2D* before0 = set.views[0].keypoints.data();
  std::set<const Keypoint2D*> seen;
  for (int f = 40; f < 80; ++f) {
    a.Push(View(0, f), f * kPeriod);
    a.Push(View(1, f), f * kPeriod);
    ASSERT_TRUE(a.Pop(f * kPeriod, &set));
    seen.insert(set.views[0].keypoints.data());
  }
  // The same two buffers come round again (the slot's and the caller's): nothing new was
  // allocated.
  EXPECT_EQ(seen.size(), 2u);
  EXPECT_TRUE(seen.count(before0));
}

TEST(FrameAssembler, GroupsByTimestampWithinTolerance) {
  FrameAssembler a(Config(3, AssemblyMode::kTimestamp));
  FrameSet set;
  // Free-running cameras: capture times off by up to 3 us, frame numbers unrelated.
  a.Push(View(0, 100, 1'000'000), 0);
  a.Push(View(1, 7, 1'002'000), 10);
  a.Push(View(2, -1, 998'000), 20);
  ASSERT_TRUE(a.Pop(20, &set));
  EXPECT_TRUE(set.complete());
  EXPECT_EQ(set.capture_time_ns, 1'000'000);
  EXPECT_EQ(set.frame_number, 100);  // round(1'000'000 / period)
  // Next frame: one camera 4 us off is still in (tolerance = half a period = 5 us).
  a.Push(View(0, 101, 1'010'000), 30);
  a.Push(View(1, 8, 1'014'000), 40);
  EXPECT_EQ(a.Push(View(2, -1, 1'004'000), 50),
            PushResult::kLate);  // belongs to the set already out
  ASSERT_TRUE(a.Pop(30 + 15'000, &set));
  EXPECT_EQ(set.num_present, 2);
  EXPECT_EQ(set.capture_time_ns, 1'012'000);
}

TEST(FrameAssembler, RestartedFrameCounterResyncs) {
  FrameAssembler a(Config(1));
  FrameSet set;
  for (int f = 1000; f < 1003; ++f) {
    a.Push(View(0, f), 0);
    ASSERT_TRUE(a.Pop(0, &set));
  }
  EXPECT_EQ(a.Push(View(0, 990), 0), PushResult::kLate);    // a little behind: late
  EXPECT_EQ(a.Push(View(0, 0), 0), PushResult::kAccepted);  // far behind: the rig restarted
  EXPECT_EQ(a.stats().resyncs, 1u);
  ASSERT_TRUE(a.Pop(0, &set));
  EXPECT_EQ(set.frame_number, 0);
}

TEST(FrameAssembler, InvalidFramesAndConfigs) {
  FrameAssembler a(Config(2));
  EXPECT_EQ(a.Push(View(5, 1), 0), PushResult::kInvalid);
  EXPECT_EQ(a.Push(View(0, -1), 0), PushResult::kInvalid);
  EXPECT_EQ(a.stats().invalid, 2u);
  FrameAssemblerConfig bad = Config(0);
  EXPECT_THROW(FrameAssembler{bad}, InputError);
  bad = Config(2, AssemblyMode::kTimestamp);
  bad.timestamp_tolerance_ns = kPeriod;
  EXPECT_THROW(FrameAssembler{bad}, InputError);
}

// Feeds `sets` complete sets of `cameras` whose cameras arrive `spread` ns apart in all; returns
// the time the last one went out.
int64_t FeedCompleteSets(FrameAssembler* a, int cameras, int64_t first_frame, int sets,
                         int64_t spread) {
  FrameSet set;
  int64_t t = 0;
  for (int f = 0; f < sets; ++f) {
    t = (first_frame + f) * kPeriod;
    for (int c = 0; c < cameras; ++c) a->Push(View(c, first_frame + f), t + spread * c / (cameras - 1));
    EXPECT_TRUE(a->Pop(t + spread, &set));
    EXPECT_TRUE(set.complete());
  }
  return t + spread;
}

TEST(FrameAssembler, TheAdaptiveWaitLearnsHowFarApartTheCamerasArrive) {
  FrameAssemblerConfig config = Config(3);
  config.min_timeout_ns = 100;
  FrameAssembler a(config);
  FrameSet set;
  // It starts at the whole timeout and comes down as sets show a 300 ns spread.
  EXPECT_EQ(a.wait_ns(), 15'000);
  FeedCompleteSets(&a, 3, 0, 40, 300);
  EXPECT_GT(a.wait_ns(), 450);
  EXPECT_LT(a.wait_ns(), 15'000);
  FeedCompleteSets(&a, 3, 40, 400, 300);
  EXPECT_EQ(a.wait_ns(), 450);  // 1.5 x 300
  // A set that lost camera 2 now goes out 450 ns after its first camera, not 15'000.
  const int64_t t = 500 * kPeriod;
  a.Push(View(0, 500), t);
  a.Push(View(1, 500), t + 100);
  EXPECT_EQ(a.NextDeadline(), t + 450);
  EXPECT_FALSE(a.Pop(t + 449, &set));
  ASSERT_TRUE(a.Pop(t + 450, &set));
  EXPECT_EQ(set.num_present, 2);
  // Camera 2 was only late, by 2'000 ns: the next sets wait for it.
  EXPECT_EQ(a.Push(View(2, 500), t + 2'000), PushResult::kLate);
  EXPECT_EQ(a.wait_ns(), 3'000);
  a.Push(View(0, 501), t + kPeriod);
  EXPECT_EQ(a.NextDeadline(), t + kPeriod + 3'000);
}

TEST(FrameAssembler, TheAdaptiveWaitStaysWithinItsBounds) {
  FrameAssemblerConfig config = Config(3);
  config.min_timeout_ns = 1'000;
  FrameAssembler a(config);
  FeedCompleteSets(&a, 3, 0, 400, 0);  // cameras in step: the floor
  EXPECT_EQ(a.wait_ns(), 1'000);
  FeedCompleteSets(&a, 3, 400, 1, 12'000);  // one slow set: 1.5 x 12'000 is past the timeout
  EXPECT_EQ(a.wait_ns(), 15'000);
  // Off: the whole timeout, whatever the sets showed.
  config.adaptive_timeout = false;
  FrameAssembler fixed(config);
  FeedCompleteSets(&fixed, 3, 0, 400, 0);
  EXPECT_EQ(fixed.wait_ns(), 15'000);
  // The default floor (1 ms) is longer than these 10 us periods' timeout: the timeout it is.
  FrameAssembler default_floor(Config(3));
  FeedCompleteSets(&default_floor, 3, 0, 400, 0);
  EXPECT_EQ(default_floor.wait_ns(), 15'000);
}

TEST(FrameAssembler, FlushEmptiesEverything) {
  FrameAssembler a(Config(3));
  FrameSet set;
  a.Push(View(0, 1), 0);
  a.Push(View(0, 2), 0);
  ASSERT_TRUE(a.Flush(&set));
  EXPECT_EQ(set.frame_number, 1);
  ASSERT_TRUE(a.Flush(&set));
  EXPECT_EQ(set.frame_number, 2);
  EXPECT_FALSE(a.Flush(&set));
  EXPECT_FALSE(a.NextDeadline().has_value());
}

}  // namespace
}  // namespace mocap
