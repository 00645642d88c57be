#include "service/output/viewer/viewer_messages.h"

#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "ik/bvh.h"
#include "service/output/skeleton_wire.h"
#include "tests/ik/test_paths.h"

namespace mocap {
namespace {

using nlohmann::json;

// A frame of the committed walk clip as the publisher sends it, and its FK in metres.
struct WalkFrame {
  pb::SkeletonDef def;
  pb::Frame frame;
  WorldPose world;
};

WalkFrame MakeWalkFrame(int index) {
  const Bvh bvh = ReadBvh(test::DataPath("bvh/walk_turn_left_90f.bvh"));
  WalkFrame w;
  w.def = SkeletonDefFromSkeleton(bvh.skeleton, "actor", 0.01, HumanoidBones(bvh.skeleton, {}));
  PoseEncoder encoder(bvh.skeleton, 0.01);
  w.frame.set_sequence(7);
  w.frame.set_publish_time_ns(123456789);
  pb::SubjectPose* pose = w.frame.add_subjects();
  pose->set_subject("actor");
  pose->set_tracking(pb::TRACKING_OK);
  encoder.Encode(bvh.motion.frame(index), pose);
  for (int j = 0; j < bvh.skeleton.num_joints(); ++j) pose->add_joint_confidence(0.5f);
  ForwardKinematics(bvh.skeleton, bvh.motion.frame(index), &w.world);
  return w;
}

TEST(ViewerFrameEncoder, SendsWorldPositionsInMetresFromTheWire) {
  WalkFrame w = MakeWalkFrame(40);
  ViewerFrameEncoder encoder;
  encoder.SetSkeleton(w.def);
  std::string text;
  encoder.Encode(w.frame, &text);
  const json message = json::parse(text);
  EXPECT_EQ(message["type"], "frame");
  EXPECT_EQ(message["sequence"], 7);
  const json& subject = message["subjects"][0];
  EXPECT_EQ(subject["name"], "actor");
  EXPECT_EQ(subject["tracking"], "ok");
  ASSERT_EQ(subject["positions_m"].size(), w.world.position.size());
  ASSERT_EQ(subject["rotations"].size(), w.world.position.size());
  // The clip's own FK (centimetres) scaled to metres: the same points to the printed precision.
  for (size_t j = 0; j < w.world.position.size(); ++j)
    for (int k = 0; k < 3; ++k)
      EXPECT_NEAR(subject["positions_m"][j][k].get<double>(), w.world.position[j][k] * 0.01, 2e-5)
          << "joint " << j;
  EXPECT_NEAR(subject["confidence"][3].get<double>(), 0.5, 1e-6);
  // One translation per translating joint, as on the wire.
  const pb::SubjectPose& pose = w.frame.subjects(0);
  ASSERT_EQ(subject["translations_m"].size(),
            static_cast<size_t>(pose.local_translations_m_size()));
  EXPECT_NEAR(subject["translations_m"][0][1].get<double>(), pose.local_translations_m(0).y(),
              1e-5);
}

TEST(ViewerFrameEncoder, ASubjectWithoutDefinitionHasNoPositions) {
  WalkFrame w = MakeWalkFrame(0);
  w.frame.mutable_subjects(0)->set_subject("stranger \"quoted\"");
  ViewerFrameEncoder encoder;
  encoder.SetSkeleton(w.def);
  std::string text;
  encoder.Encode(w.frame, &text);
  const json message = json::parse(text);  // the name is escaped
  EXPECT_EQ(message["subjects"][0]["name"], "stranger \"quoted\"");
  EXPECT_TRUE(message["subjects"][0]["positions_m"].empty());
}

TEST(ViewerFrameEncoder, ARemovedSkeletonLeavesItsSubjectWithoutPositions) {
  WalkFrame w = MakeWalkFrame(10);
  pb::SkeletonDef other = w.def;
  other.set_subject("subject_2");
  *w.frame.add_subjects() = w.frame.subjects(0);
  w.frame.mutable_subjects(1)->set_subject("subject_2");
  ViewerFrameEncoder encoder;
  encoder.SetSkeleton(w.def);
  encoder.SetSkeleton(other);
  std::string text;
  encoder.Encode(w.frame, &text);
  EXPECT_FALSE(json::parse(text)["subjects"][1]["positions_m"].empty());
  encoder.RemoveSkeleton("subject_2");
  encoder.Encode(w.frame, &text);
  const json message = json::parse(text);
  EXPECT_FALSE(message["subjects"][0]["positions_m"].empty());
  EXPECT_TRUE(message["subjects"][1]["positions_m"].empty());
  EXPECT_TRUE(encoder.positions("subject_2").empty());
}

TEST(ViewerMessages, SubjectEventNamesTheSubjectAndWhatHappened) {
  pb::SubjectEvent event;
  event.set_subject("subject_3");
  event.set_kind(pb::SubjectEvent::LOST);
  event.set_frame_number(812);
  json message = json::parse(ViewerSubjectMessage(event));
  EXPECT_EQ(message["type"], "subject");
  EXPECT_EQ(message["subject"], "subject_3");
  EXPECT_EQ(message["event"], "lost");
  EXPECT_EQ(message["frame_number"], 812);
  event.set_kind(pb::SubjectEvent::APPEARED);
  message = json::parse(ViewerSubjectMessage(event));
  EXPECT_EQ(message["event"], "appeared");
}

TEST(ViewerFrameEncoder, NonFiniteNumbersGoOutAsNull) {
  WalkFrame w = MakeWalkFrame(0);
  w.frame.mutable_subjects(0)->set_reprojection_error_px(std::numeric_limits<float>::quiet_NaN());
  ViewerFrameEncoder encoder;
  std::string text;
  encoder.Encode(w.frame, &text);
  EXPECT_TRUE(json::parse(text)["subjects"][0]["reprojection_error_px"].is_null());
}

TEST(ViewerMessages, SkeletonListsJointsParentsAndOffsets) {
  const WalkFrame w = MakeWalkFrame(0);
  const json message = json::parse(ViewerSkeletonMessage(w.def));
  EXPECT_EQ(message["type"], "skeleton");
  ASSERT_EQ(message["joints"].size(), static_cast<size_t>(w.def.joint_names_size()));
  EXPECT_EQ(message["joints"][0]["parent"], -1);
  EXPECT_EQ(message["joints"][0]["translating"], true);
  EXPECT_EQ(message["joints"][w.def.joint_names_size() - 1]["translating"], false);
  EXPECT_EQ(message["joints"][1]["name"], w.def.joint_names(1));
  EXPECT_NEAR(message["joints"][1]["offset_m"][1].get<double>(), w.def.rest_offsets_m(1).y(),
              1e-12);
}

TEST(ViewerMessages, CamerasArePlacedInTheWireWorld) {
  Rig rig;
  Camera c;
  c.name = "cam";
  c.width = 640;
  c.height = 480;
  c.fx = c.fy = 500;
  c.cx = 320;
  c.cy = 240;
  // The camera at (1, 2, 3) in a Z-up world, looking along the world's +X.
  Eigen::Matrix3d world_from_cam;
  world_from_cam.col(0) = Eigen::Vector3d(0, -1, 0);  // image right
  world_from_cam.col(1) = Eigen::Vector3d(0, 0, -1);  // image down
  world_from_cam.col(2) = Eigen::Vector3d(1, 0, 0);   // forward
  SetRotation(world_from_cam.transpose(), &c);
  c.translation_m = -(world_from_cam.transpose() * Eigen::Vector3d(1, 2, 3));
  rig.cameras.push_back(c);
  const Eigen::Quaterniond wire_from_world = WireFromWorld("z");
  const json cam = json::parse(ViewerCamerasMessage(rig, wire_from_world))["cameras"][0];
  const Eigen::Vector3d expected = wire_from_world * Eigen::Vector3d(1, 2, 3);  // (1, 3, -2)
  for (int k = 0; k < 3; ++k) EXPECT_NEAR(cam["position_m"][k].get<double>(), expected[k], 1e-9);
  const Eigen::Quaterniond q(cam["rotation"][3], cam["rotation"][0], cam["rotation"][1],
                             cam["rotation"][2]);
  // Forward (+Z of the camera) is the world's +X, which the wire keeps as +X; down is -Y.
  EXPECT_NEAR((q * Eigen::Vector3d::UnitZ() - Eigen::Vector3d::UnitX()).norm(), 0, 1e-9);
  EXPECT_NEAR((q * Eigen::Vector3d::UnitY() - Eigen::Vector3d(0, -1, 0)).norm(), 0, 1e-9);
}

TEST(ViewerMessages, StatusCarriesCamerasAndCounters) {
  pb::Status status;
  pb::CameraStatus* cam = status.add_cameras();
  cam->set_name("cam_01");
  cam->set_active(true);
  cam->set_frames_received(99);
  cam->set_last_frame_age_ns(-1);
  ViewerCounters counters;
  counters.frames_dropped = 5;
  const json message = json::parse(ViewerStatusMessage(status, counters));
  EXPECT_EQ(message["cameras"][0]["name"], "cam_01");
  EXPECT_EQ(message["cameras"][0]["frames_received"], 99);
  EXPECT_EQ(message["cameras"][0]["last_frame_age_ms"], -1.0);
  EXPECT_EQ(message["viewer"]["frames_dropped"], 5);
}

}  // namespace
}  // namespace mocap
