#include "ik/fk.h"

#include <gtest/gtest.h>

#include <random>

#include "ik/bvh.h"
#include "tests/ik/test_paths.h"

namespace mocap {
namespace {

void ExpectPosition(const WorldPose& w, const Skeleton& s, const char* joint, Eigen::Vector3d expected) {
  const int j = s.Find(joint);
  ASSERT_GE(j, 0) << joint;
  EXPECT_LT((w.position[j] - expected).norm(), 1e-9) << joint << ": " << w.position[j].transpose();
}

TEST(ForwardKinematics, HandComputedPoses) {
  const Bvh bvh = ReadBvh(test::DataPath("bvh/tiny.bvh"));
  const Skeleton& s = bvh.skeleton;
  WorldPose w;
  ForwardKinematics(s, bvh.motion.frame(0), &w);
  ExpectPosition(w, s, "Hips", {1, 2, 3});
  ExpectPosition(w, s, "Chest", {1, 12, 3});
  ExpectPosition(w, s, "Chest_End", {1, 17, 3});
  ExpectPosition(w, s, "Leg", {3, 1, 3});
  ExpectPosition(w, s, "Leg_End", {3, -7, 3});

  // Frame 1: Hips Rz(90); Chest (ZXY) Rx(90); Leg (XYZ) Rz(-90).
  ForwardKinematics(s, bvh.motion.frame(1), &w);
  ExpectPosition(w, s, "Chest", {-9, 2, 3});
  ExpectPosition(w, s, "Chest_End", {-9, 2, 8});
  ExpectPosition(w, s, "Leg", {2, 4, 3});
  ExpectPosition(w, s, "Leg_End", {2, -4, 3});
  // Orientation of the Leg: Rz(90) * Rz(-90) = identity.
  EXPECT_NEAR(w.orientation[s.Find("Leg")].angularDistance(Eigen::Quaterniond::Identity()), 0, 1e-12);
}

TEST(ForwardKinematics, ChannelsRoundTripThroughLocalPose) {
  const Bvh bvh = ReadBvh(test::DataPath("bvh/walk_turn_left_90f.bvh"));
  const Skeleton& s = bvh.skeleton;
  LocalPose local;
  std::vector<double> channels(s.num_channels());
  WorldPose a, b;
  for (int f = 0; f < bvh.motion.num_frames; ++f) {
    const double* original = bvh.motion.frame(f);
    LocalPoseFromChannels(s, original, &local);
    ChannelsFromLocalPose(s, local, original, channels.data());
    // Nearest to the original: the very same angles come back.
    for (int c = 0; c < s.num_channels(); ++c) ASSERT_NEAR(channels[c], original[c], 1e-6) << f << " " << c;
    // Without a hint: other angles perhaps, but the same pose.
    ChannelsFromLocalPose(s, local, nullptr, channels.data());
    ForwardKinematics(s, original, &a);
    ForwardKinematics(s, channels.data(), &b);
    for (int j = 0; j < s.num_joints(); ++j) ASSERT_LT((a.position[j] - b.position[j]).norm(), 1e-6);
  }
}

TEST(ForwardKinematics, BoneLengthsArePreserved) {
  const Bvh bvh = ReadBvh(test::DataPath("bvh/bow_active_30f.bvh"));
  const Skeleton& s = bvh.skeleton;
  WorldPose w;
  for (int f = 0; f < bvh.motion.num_frames; ++f) {
    ForwardKinematics(s, bvh.motion.frame(f), &w);
    for (int j = 2; j < s.num_joints(); ++j) {  // below Hips: translation = offset
      const double bone = (w.position[j] - w.position[s.parent(j)]).norm();
      EXPECT_NEAR(bone, s.offset(j).norm(), 1e-9);
    }
  }
}

}  // namespace
}  // namespace mocap
