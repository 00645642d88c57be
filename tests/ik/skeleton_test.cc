#include "ik/skeleton.h"

#include <gtest/gtest.h>

#include "ik/bvh.h"
#include "ik/input_error.h"
#include "tests/ik/test_paths.h"

namespace mocap {
namespace {

TEST(Skeleton, FlatFormIsDepthFirstWithParentsFirst) {
  const Skeleton s = ReadBvh(test::DataPath("bvh/bow_active_30f.bvh")).skeleton;
  ASSERT_GT(s.num_joints(), 0);
  EXPECT_EQ(s.parent(0), -1);
  for (int j = 1; j < s.num_joints(); ++j) EXPECT_LT(s.parent(j), j);
  EXPECT_EQ(s.Find("joint_Root"), 0);
  EXPECT_EQ(s.parent(s.Find("Hips")), 0);
  EXPECT_EQ(s.parent(s.Find("LowerArm_L")), s.Find("UpperArm_L"));
  EXPECT_EQ(s.Find("Head_End"), s.Find("Head") + 1);
  EXPECT_EQ(s.Find("NoSuchJoint"), -1);
  EXPECT_TRUE(s.IsAncestorOrSelf(s.Find("Hips"), s.Find("Hand_R")));
  EXPECT_FALSE(s.IsAncestorOrSelf(s.Find("UpperLeg_L"), s.Find("Hand_R")));
  // Channels are laid out contiguously in joint order.
  int next = 0;
  for (int j = 0; j < s.num_joints(); ++j) {
    EXPECT_EQ(s.channels(j).first, next);
    next += s.channels(j).count;
  }
  EXPECT_EQ(next, s.num_channels());
  EXPECT_EQ(s.RotationChannelIndices().size(), 22u * 3);
}

TEST(Skeleton, RawRoundTrip) {
  const Skeleton s = ReadBvh(test::DataPath("bvh/bow_active_30f.bvh")).skeleton;
  const Skeleton back = Skeleton::Build(s.ToRaw());
  ASSERT_EQ(back.num_joints(), s.num_joints());
  for (int j = 0; j < s.num_joints(); ++j) {
    EXPECT_EQ(back.name(j), s.name(j));
    EXPECT_EQ(back.parent(j), s.parent(j));
    EXPECT_EQ(back.offset(j), s.offset(j));
    EXPECT_EQ(back.channel_types(j), s.channel_types(j));
  }
}

TEST(Skeleton, RejectsUnsupportedLayouts) {
  RawSkeleton raw;
  raw.root.name = "Hips";
  raw.root.channels = {ChannelType::kXrotation, ChannelType::kYrotation};
  EXPECT_THROW(Skeleton::Build(raw), InputError);
  raw.root.channels = {ChannelType::kXrotation, ChannelType::kXrotation, ChannelType::kZrotation};
  EXPECT_THROW(Skeleton::Build(raw), InputError);
  raw.root.channels = {ChannelType::kZrotation, ChannelType::kYrotation, ChannelType::kXrotation};
  RawJoint child;
  child.name = "Hips";  // duplicate name
  raw.root.children.push_back(child);
  EXPECT_THROW(Skeleton::Build(raw), InputError);
  raw.root.children[0].name = "Spine";
  const Skeleton s = Skeleton::Build(raw);
  EXPECT_EQ(s.channels(0).rotation_order, EulerOrder::kZYX);
  EXPECT_FALSE(s.channels(1).has_rotation());
}

TEST(Skeleton, InterleavedChannelsAreIndexedByType) {
  RawSkeleton raw;
  raw.root.name = "Hips";
  raw.root.channels = {ChannelType::kZrotation, ChannelType::kXposition, ChannelType::kXrotation,
                       ChannelType::kYposition, ChannelType::kYrotation, ChannelType::kZposition};
  const Skeleton s = Skeleton::Build(raw);
  EXPECT_EQ(s.channels(0).position, (std::array<int, 3>{1, 3, 5}));
  EXPECT_EQ(s.channels(0).rotation, (std::array<int, 3>{0, 2, 4}));
  EXPECT_EQ(s.channels(0).rotation_order, EulerOrder::kZXY);
}

}  // namespace
}  // namespace mocap
