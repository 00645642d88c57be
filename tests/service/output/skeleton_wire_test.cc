#include "service/output/skeleton_wire.h"

#include <gtest/gtest.h>

#include <set>

#include "ik/bvh.h"
#include "ik/fk.h"
#include "ik/input_error.h"
#include "tests/ik/test_paths.h"

namespace mocap {
namespace {

TEST(HumanoidBoneName, CommonNamingSchemes) {
  EXPECT_EQ(HumanoidBoneName("Hips"), "Hips");
  EXPECT_EQ(HumanoidBoneName("UpperArm_L"), "LeftUpperArm");
  EXPECT_EQ(HumanoidBoneName("LowerLeg_R"), "RightLowerLeg");
  EXPECT_EQ(HumanoidBoneName("Shoulder_L"), "LeftShoulder");
  EXPECT_EQ(HumanoidBoneName("Toes_R"), "RightToes");
  EXPECT_EQ(HumanoidBoneName("mixamorig:LeftUpLeg"), "LeftUpperLeg");
  EXPECT_EQ(HumanoidBoneName("mixamorig:RightForeArm"), "RightLowerArm");
  EXPECT_EQ(HumanoidBoneName("LeftHand"), "LeftHand");
  EXPECT_EQ(HumanoidBoneName("hand.R"), "RightHand");
  EXPECT_EQ(HumanoidBoneName("L_Thigh"), "LeftUpperLeg");
  EXPECT_EQ(HumanoidBoneName("pelvis"), "Hips");
  EXPECT_EQ(HumanoidBoneName("Spine"), "Spine");
  EXPECT_EQ(HumanoidBoneName("Chest"), "Chest");
  EXPECT_EQ(HumanoidBoneName("joint_Root"), "");
  EXPECT_EQ(HumanoidBoneName("Hand"), "");    // a hand needs a side
  EXPECT_EQ(HumanoidBoneName("Head_L"), "");  // the head has none
  EXPECT_EQ(HumanoidBoneName("Tail"), "");
}

TEST(HumanoidBones, MapsTheBundledSkeletonOncePerBone) {
  const Bvh bvh = ReadBvh(test::ShippedDataPath("clips/walk_normal.bvh"));
  const Skeleton& s = bvh.skeleton;
  const std::vector<std::string> bones = HumanoidBones(s, {});
  ASSERT_EQ(static_cast<int>(bones.size()), s.num_joints());
  EXPECT_EQ(bones[s.Find("joint_Root")], "");
  EXPECT_EQ(bones[s.Find("Hips")], "Hips");
  EXPECT_EQ(bones[s.Find("UpperArm_L")], "LeftUpperArm");
  EXPECT_EQ(bones[s.Find("Foot_R")], "RightFoot");
  std::set<std::string> seen;
  int mapped = 0;
  for (int j = 0; j < s.num_joints(); ++j) {
    if (s.is_end_site(j)) {
      EXPECT_EQ(bones[j], "");
    }
    if (bones[j].empty()) continue;
    EXPECT_TRUE(seen.insert(bones[j]).second) << bones[j] << " twice";
    ++mapped;
  }
  EXPECT_EQ(mapped, 21);  // every joint but joint_Root
  const auto overridden = HumanoidBones(s, {{"Chest", "UpperChest"}, {"Hips", ""}});
  EXPECT_EQ(overridden[s.Find("Chest")], "UpperChest");
  EXPECT_EQ(overridden[s.Find("Hips")], "");
  EXPECT_THROW(HumanoidBones(s, {{"NoSuchJoint", "Hips"}}), InputError);
  EXPECT_THROW(HumanoidBones(s, {{"Hips", "Pelvis"}}), InputError);
}

TEST(SkeletonDef, RoundTripsTheSkeleton) {
  const Bvh bvh = ReadBvh(test::ShippedDataPath("clips/walk_normal.bvh"));
  const Skeleton& s = bvh.skeleton;
  const pb::SkeletonDef def = SkeletonDefFromSkeleton(s, "actor", 0.01, HumanoidBones(s, {}));
  EXPECT_EQ(def.subject(), "actor");
  ASSERT_EQ(def.joint_names_size(), s.num_joints());
  EXPECT_EQ(def.parents(0), -1);
  // joint_Root and Hips carry position channels in the clip.
  ASSERT_EQ(def.translating_joints_size(), 2);
  EXPECT_EQ(def.translating_joints(1), s.Find("Hips"));
  EXPECT_NEAR(def.rest_offsets_m(s.Find("Spine")).x(), s.offset(s.Find("Spine")).x() * 0.01, 1e-12);
  const Skeleton back = SkeletonFromDef(def, 100.0);
  ASSERT_EQ(back.num_joints(), s.num_joints());
  for (int j = 0; j < s.num_joints(); ++j) {
    EXPECT_EQ(back.name(j), s.name(j));
    EXPECT_EQ(back.parent(j), s.parent(j));
    EXPECT_EQ(back.is_end_site(j), s.is_end_site(j));
    EXPECT_LT((back.offset(j) - s.offset(j)).norm(), 1e-9);
    if (!s.is_end_site(j)) {
      EXPECT_EQ(back.channels(j).rotation_order, s.channels(j).rotation_order);
    }
  }
  pb::SkeletonDef broken = def;
  broken.set_parents(3, 7);
  EXPECT_THROW(SkeletonFromDef(broken), InputError);
  broken = def;
  broken.set_channel_orders(2, "ZZY");
  EXPECT_THROW(SkeletonFromDef(broken), InputError);
}

// Encode -> decode -> FK gives the clip's joint positions (in metres), and quaternion signs stay
// continuous from frame to frame.
TEST(PoseEncoder, WirePosesReproduceTheClip) {
  const Bvh bvh = ReadBvh(test::DataPath("bvh/walk_turn_left_90f.bvh"));
  const Skeleton& s = bvh.skeleton;
  const pb::SkeletonDef def = SkeletonDefFromSkeleton(s, "actor", 0.01, HumanoidBones(s, {}));
  const Skeleton wire_skeleton = SkeletonFromDef(def, 1.0);
  PoseEncoder encoder(s, 0.01);
  pb::SubjectPose pose, previous;
  LocalPose local;
  WorldPose expected, actual;
  for (int f = 0; f < bvh.motion.num_frames; ++f) {
    encoder.Encode(bvh.motion.frame(f), &pose);
    ASSERT_TRUE(LocalPoseFromWire(wire_skeleton, def, pose, 1.0, &local));
    ForwardKinematics(wire_skeleton, local, &actual);
    ForwardKinematics(s, bvh.motion.frame(f), &expected);
    for (int j = 0; j < s.num_joints(); ++j)
      ASSERT_LT((actual.position[j] - expected.position[j] * 0.01).norm(), 1e-9)
          << "frame " << f << " joint " << j;
    // The root translation is joint 0's position in the world, in metres.
    const pb::Vec3& root = pose.root_translation_m();
    ASSERT_LT((Eigen::Vector3d(root.x(), root.y(), root.z()) - expected.position[0] * 0.01).norm(),
              1e-12)
        << "frame " << f;
    if (f > 0) {
      for (int j = 0; j < s.num_joints(); ++j) {
        const pb::Quat& a = pose.local_rotations(j);
        const pb::Quat& b = previous.local_rotations(j);
        EXPECT_GE(a.x() * b.x() + a.y() * b.y() + a.z() * b.z() + a.w() * b.w(), 0.0);
      }
    }
    previous = pose;
  }
}

TEST(PoseEncoder, ZUpWorldsAreTurnedYUp) {
  const Bvh bvh = ReadBvh(test::DataPath("bvh/tiny.bvh"));
  const Skeleton& s = bvh.skeleton;
  std::vector<double> channels(s.num_channels(), 0.0);
  const JointChannels& root = s.channels(0);
  ASSERT_TRUE(root.has_position());
  channels[root.position[2]] = 1.0;  // 1 unit up in a Z-up world
  PoseEncoder encoder(s, 1.0, WireFromWorld("z"));
  pb::SubjectPose pose;
  encoder.Encode(channels.data(), &pose);
  EXPECT_NEAR(pose.root_translation_m().y(), 1.0, 1e-12);
  EXPECT_NEAR(pose.root_translation_m().z(), 0.0, 1e-12);
}

TEST(TrackingStateName, NamesEveryStateAndNothingElse) {
  EXPECT_STREQ(TrackingStateName(pb::TRACKING_OK), "ok");
  EXPECT_STREQ(TrackingStateName(pb::TRACKING_DEGRADED), "degraded");
  EXPECT_STREQ(TrackingStateName(pb::TRACKING_LOST), "lost");
  EXPECT_STREQ(TrackingStateName(pb::TRACKING_INITIALIZING), "initializing");
  EXPECT_STREQ(TrackingStateName(pb::TRACKING_UNKNOWN), "unknown");
}

}  // namespace
}  // namespace mocap
