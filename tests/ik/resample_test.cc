#include "ik/resample.h"

#include <gtest/gtest.h>

#include <cmath>

#include "ik/fk.h"
#include "ik/input_error.h"
#include "ik/rotation.h"
#include "tests/ik/test_paths.h"

namespace mocap {
namespace {

TEST(ResampleMotion, SameRateGivesTheSameFrames) {
  const Bvh bvh = ReadBvh(test::DataPath("bvh/walk_turn_left_90f.bvh"));
  const Motion out = ResampleMotion(bvh.skeleton, bvh.motion, bvh.motion.fps());
  ASSERT_EQ(out.num_frames, bvh.motion.num_frames);
  for (size_t i = 0; i < out.values.size(); ++i) EXPECT_EQ(out.values[i], bvh.motion.values[i]);
}

TEST(ResampleMotion, DoubleRateKeepsTheFramesAndSlerpsBetween) {
  const Bvh bvh = ReadBvh(test::DataPath("bvh/walk_turn_left_90f.bvh"));
  const Motion out = ResampleMotion(bvh.skeleton, bvh.motion, 2 * bvh.motion.fps());
  ASSERT_EQ(out.num_frames, 2 * bvh.motion.num_frames - 1);
  EXPECT_NEAR(out.frame_time_s, bvh.motion.frame_time_s / 2, 1e-12);
  LocalPose a, b, m;
  for (int t = 0; t + 1 < bvh.motion.num_frames; ++t) {
    for (int c = 0; c < out.num_channels; ++c)
      EXPECT_EQ(out.frame(2 * t)[c], bvh.motion.frame(t)[c]);
    LocalPoseFromChannels(bvh.skeleton, bvh.motion.frame(t), &a);
    LocalPoseFromChannels(bvh.skeleton, bvh.motion.frame(t + 1), &b);
    LocalPoseFromChannels(bvh.skeleton, out.frame(2 * t + 1), &m);
    for (int j = 0; j < bvh.skeleton.num_joints(); ++j) {
      // Halfway on the sphere: as far from either end, half their distance.
      const double ab = GeodesicDistanceDeg(a.rotation[j], b.rotation[j]);
      EXPECT_NEAR(GeodesicDistanceDeg(a.rotation[j], m.rotation[j]), ab / 2, 1e-6);
      EXPECT_NEAR(GeodesicDistanceDeg(m.rotation[j], b.rotation[j]), ab / 2, 1e-6);
      EXPECT_LT((m.translation[j] - 0.5 * (a.translation[j] + b.translation[j])).norm(), 1e-9);
    }
    // Euler angles stay continuous: no 360 degree jump next to the input frames.
    for (int ch : bvh.skeleton.RotationChannelIndices()) {
      EXPECT_LT(std::abs(out.frame(2 * t + 1)[ch] - out.frame(2 * t)[ch]), 90.0);
    }
  }
}

TEST(ResampleMotion, RefusesABadRate) {
  const Bvh bvh = ReadBvh(test::DataPath("bvh/walk_turn_left_90f.bvh"));
  EXPECT_THROW(ResampleMotion(bvh.skeleton, bvh.motion, 0.0), InputError);
  EXPECT_THROW(ResampleMotion(bvh.skeleton, bvh.motion, -30.0), InputError);
}

}  // namespace
}  // namespace mocap
