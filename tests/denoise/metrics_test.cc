#include "denoise/metrics.h"

#include <gtest/gtest.h>

#include <cmath>

#include "tests/denoise/test_clips.h"

namespace mocap {
namespace {

TEST(MetricsAccumulator, IdenticalMotionHasNoError) {
  const Bvh& clip = test::TurnClip();
  const ChannelLayout layout = ChannelLayout::FromSkeleton(clip.skeleton);
  MetricsAccumulator acc(clip.skeleton, layout, 10.0);
  acc.AddClip(clip.motion.values.data(), clip.motion.values.data(), nullptr,
              clip.motion.num_frames);
  const DenoiseMetrics m = acc.Result();
  EXPECT_EQ(m.frames, clip.motion.num_frames);
  EXPECT_NEAR(m.angle_rmse_deg, 0.0, 1e-12);
  EXPECT_NEAR(m.geodesic_deg, 0.0, 1e-4);
  EXPECT_NEAR(m.mpjpe_mm, 0.0, 1e-9);
  EXPECT_NEAR(m.accel_mm, 0.0, 1e-9);
}

TEST(MetricsAccumulator, KnownErrorsGiveKnownNumbers) {
  const Bvh& clip = test::TurnClip();
  const ChannelLayout layout = ChannelLayout::FromSkeleton(clip.skeleton);
  const int C = layout.num_channels, na = layout.num_angles(), frames = clip.motion.num_frames;
  std::vector<double> estimate = clip.motion.values;
  // Toes_L's first angle off by 10 degrees in every frame; the root translation way off (it
  // must not count: FK uses the clean root).
  const int toes = static_cast<int>(std::find(layout.names.begin(), layout.names.end(), "Toes_L") -
                                    layout.names.begin());
  std::vector<uint8_t> mask(static_cast<size_t>(frames) * na, 0);
  for (int t = 0; t < frames; ++t) {
    estimate[t * C + layout.angle_channels[3 * toes]] +=
        10.0 + 360.0;  // a whole turn must not count either
    for (int r : layout.root_channels) estimate[t * C + r] += 50.0;
    if (t < 10) mask[t * na + 3 * toes] = 1;
  }
  MetricsAccumulator acc(clip.skeleton, layout, 10.0);
  acc.AddClip(clip.motion.values.data(), estimate.data(), mask.data(), frames);
  const DenoiseMetrics m = acc.Result();
  EXPECT_NEAR(m.angle_rmse_deg, 10.0 / std::sqrt(na), 1e-9);
  EXPECT_NEAR(m.spike_angle_rmse_deg, 10.0, 1e-9);
  EXPECT_EQ(m.spike_angles, 10);
  EXPECT_NEAR(m.geodesic_deg, 10.0 / layout.num_joints(), 1e-6);
  EXPECT_NEAR(m.angle_rmse_per_angle_deg[3 * toes], 10.0, 1e-9);
  // Only Toes_L's end site moves, and it sits on the joint (zero offset): no position error.
  EXPECT_NEAR(m.mpjpe_mm, 0.0, 1e-9);
  // A constant error in a rotation above a bone moves its child: LowerLeg_L's first angle.
  std::vector<double> bent = clip.motion.values;
  const int shin = static_cast<int>(
      std::find(layout.names.begin(), layout.names.end(), "LowerLeg_L") - layout.names.begin());
  for (int t = 0; t < frames; ++t) bent[t * C + layout.angle_channels[3 * shin]] += 5.0;
  MetricsAccumulator acc2(clip.skeleton, layout, 10.0);
  acc2.AddClip(clip.motion.values.data(), bent.data(), nullptr, frames);
  EXPECT_GT(acc2.Result().mpjpe_mm, 1.0);
  // Angles-only accumulators skip the geometry.
  MetricsAccumulator fast(clip.skeleton, layout, 10.0, true);
  fast.AddClip(clip.motion.values.data(), estimate.data(), mask.data(), frames);
  EXPECT_NEAR(fast.Result().angle_rmse_deg, m.angle_rmse_deg, 1e-12);
  EXPECT_EQ(fast.Result().mpjpe_mm, 0.0);
}

}  // namespace
}  // namespace mocap
