#include "denoise/channel_layout.h"

#include <gtest/gtest.h>

#include <cmath>

#include "ik/input_error.h"
#include "tests/denoise/test_clips.h"

namespace mocap {
namespace {

TEST(ChannelLayout, SharedSkeletonLeavesOutThePlacementRootAndTranslations) {
  const Skeleton& skeleton = test::WalkClip().skeleton;
  const ChannelLayout layout = ChannelLayout::FromSkeleton(skeleton);
  // joint_Root (static placement node) is excluded; Hips .. Toes_R remain: 21 joints.
  EXPECT_EQ(layout.num_joints(), 21);
  EXPECT_EQ(layout.num_angles(), 63);
  EXPECT_EQ(layout.names[0], "Hips");
  EXPECT_EQ(layout.parent[0], -1);
  // Root channels: joint_Root's 6 and Hips' 3 positions.
  EXPECT_EQ(layout.root_channels.size(), 9u);
  int angles = 0;
  for (bool a : layout.root_channel_is_angle) angles += a;
  EXPECT_EQ(angles, 3);
  EXPECT_EQ(layout.root_channels.size() + layout.angle_channels.size(),
            static_cast<size_t>(skeleton.num_channels()));
  // Hips' subtree is everything; a leaf's subtree is itself.
  EXPECT_EQ(layout.subtree_end[0], 21);
  const int toes = static_cast<int>(std::find(layout.names.begin(), layout.names.end(), "Toes_R") -
                                    layout.names.begin());
  EXPECT_EQ(layout.subtree_end[toes], toes + 1);
  EXPECT_NE(layout.Signature().find("Spine:ZXY"), std::string::npos);
}

TEST(ChannelLayout, SkeletonWithoutPlacementRootKeepsTheRootRotation) {
  const Bvh tiny = ReadBvh(test::DataPath("bvh/tiny.bvh"));
  const ChannelLayout layout = ChannelLayout::FromSkeleton(tiny.skeleton);
  EXPECT_EQ(layout.num_joints(), 3);  // Hips, Chest, Leg
  EXPECT_EQ(layout.root_channels.size(), 3u);
  EXPECT_EQ(layout.parent[1], 0);
  EXPECT_EQ(layout.orders[2], EulerOrder::kXYZ);
}

TEST(ChannelLayout, AnglesRoundTripThroughFrames) {
  const Bvh& clip = test::WalkClip();
  const ChannelLayout layout = ChannelLayout::FromSkeleton(clip.skeleton);
  std::vector<double> angles(layout.num_angles()),
      frame(clip.motion.frame(5), clip.motion.frame(5) + layout.num_channels);
  layout.AnglesFromFrame(frame.data(), angles.data());
  for (double& a : angles) a += 1.0;
  layout.AnglesToFrame(angles.data(), frame.data());
  for (int a = 0; a < layout.num_angles(); ++a) {
    EXPECT_DOUBLE_EQ(frame[layout.angle_channels[a]],
                     clip.motion.frame(5)[layout.angle_channels[a]] + 1.0);
  }
  for (int r : layout.root_channels) EXPECT_DOUBLE_EQ(frame[r], clip.motion.frame(5)[r]);
}

TEST(Representation, NamesParse) {
  for (Representation r :
       {Representation::kEuler, Representation::kEulerUnwrapped, Representation::kRot6d}) {
    EXPECT_EQ(ParseRepresentation(RepresentationName(r)), r);
  }
  EXPECT_FALSE(ParseRepresentation("quaternion"));
  EXPECT_EQ(FeatureWidth(Representation::kRot6d, 21), 126);
}

TEST(Representation, EulerUnwrappedRemovesWrapsInsideTheWindow) {
  const Bvh tiny = ReadBvh(test::DataPath("bvh/tiny.bvh"));
  const ChannelLayout layout = ChannelLayout::FromSkeleton(tiny.skeleton);
  const int na = layout.num_angles();
  // Angle 0 crosses +-180 between frames: 170, 179, -172 (= 188), -165 (= 195).
  std::vector<double> angles(4 * na, 0.0);
  const double a0[4] = {170, 179, -172, -165};
  for (int t = 0; t < 4; ++t) angles[t * na] = a0[t];
  std::vector<float> raw(4 * na), unwrapped(4 * na);
  EncodeWindow(Representation::kEuler, layout, angles.data(), 4, raw.data());
  EncodeWindow(Representation::kEulerUnwrapped, layout, angles.data(), 4, unwrapped.data());
  EXPECT_FLOAT_EQ(raw[2 * na], -172.0f);
  // Continuous, and the last frame lies in (-180, 180].
  EXPECT_FLOAT_EQ(unwrapped[3 * na], -165.0f);
  EXPECT_FLOAT_EQ(unwrapped[2 * na], -172.0f);
  EXPECT_FLOAT_EQ(unwrapped[1 * na], -181.0f);
  EXPECT_FLOAT_EQ(unwrapped[0], -190.0f);
  // The target follows the noisy window's turns: clean 178 next to noisy -181 becomes -182.
  std::vector<double> clean = angles;
  clean[na] = 178.0;
  std::vector<float> target(4 * na);
  EncodeTarget(Representation::kEulerUnwrapped, layout, clean.data(), angles.data(), 4,
               target.data());
  EXPECT_FLOAT_EQ(target[na], -182.0f);
  // Decoding picks the turn nearest the reference.
  double decoded[9], near[9] = {175, 0, 0, 0, 0, 0, 0, 0, 0};
  DecodeFrame(Representation::kEulerUnwrapped, layout, unwrapped.data() + na, near, decoded);
  EXPECT_DOUBLE_EQ(decoded[0], 179.0);
}

TEST(Representation, Rot6dDecodesToTheSameRotation) {
  const Bvh& clip = test::WalkClip();
  const ChannelLayout layout = ChannelLayout::FromSkeleton(clip.skeleton);
  const int na = layout.num_angles();
  std::vector<double> angles(na), back(na);
  layout.AnglesFromFrame(clip.motion.frame(40), angles.data());
  std::vector<float> features(FeatureWidth(Representation::kRot6d, layout.num_joints()));
  EncodeWindow(Representation::kRot6d, layout, angles.data(), 1, features.data());
  DecodeFrame(Representation::kRot6d, layout, features.data(), angles.data(), back.data());
  for (int f = 0; f < layout.num_joints(); ++f) {
    const Eigen::Vector3d a(angles[3 * f], angles[3 * f + 1], angles[3 * f + 2]);
    const Eigen::Vector3d b(back[3 * f], back[3 * f + 1], back[3 * f + 2]);
    EXPECT_LT(GeodesicDistanceDeg(MatrixFromEuler(a, layout.orders[f]),
                                  MatrixFromEuler(b, layout.orders[f])),
              1e-3)
        << layout.names[f];
    // Nearest the input, the angles themselves come back (Spine included: no branch flip).
    for (int k = 0; k < 3; ++k)
      EXPECT_NEAR(WrapDeg(a[k] - b[k]), 0.0, 0.05) << layout.names[f] << k;
  }
}

}  // namespace
}  // namespace mocap
