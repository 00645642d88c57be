#include "ik/keypoint_map.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <map>

#include "ik/bvh.h"
#include "ik/input_error.h"
#include "tests/ik/test_paths.h"

namespace mocap {
namespace {

const Skeleton& SharedSkeleton() {
  static const Skeleton s = ReadBvh(test::DataPath("bvh/bow_active_30f.bvh")).skeleton;
  return s;
}

TEST(KeypointMap, ShippedMapsBindEveryKeypoint) {
  for (const char* name : {"bandai_namco_halpe26.yaml", "bandai_namco_coco17.yaml", "bandai_namco_body25.yaml"}) {
    const KeypointMap map = LoadKeypointMap(test::ShippedDataPath(std::string("keypoint_maps/") + name), SharedSkeleton());
    EXPECT_EQ(map.num_bound(), map.layout->size()) << name;
    EXPECT_DOUBLE_EQ(map.skeleton_unit_m, 0.01);
  }
}

TEST(KeypointMap, LimbKeypointsSitOnJointCentres) {
  const Skeleton& s = SharedSkeleton();
  const KeypointMap map = LoadKeypointMap(test::ShippedDataPath("keypoint_maps/bandai_namco_halpe26.yaml"), s);
  const KeypointBinding& elbow = map.bindings[Halpe26().Find("left_elbow")];
  EXPECT_EQ(elbow.joint, s.Find("LowerArm_L"));
  EXPECT_EQ(elbow.offset, Eigen::Vector3d::Zero());
  const KeypointBinding& nose = map.bindings[Halpe26().Find("nose")];
  EXPECT_EQ(nose.joint, s.Find("Head"));
  EXPECT_DOUBLE_EQ(nose.weight, 0.5);
}

TEST(KeypointMap, KeypointsFromPoseAreAnatomicallyPlausible) {
  const Bvh bvh = ReadBvh(test::DataPath("bvh/bow_active_30f.bvh"));
  const KeypointMap map = LoadKeypointMap(test::ShippedDataPath("keypoint_maps/bandai_namco_halpe26.yaml"), bvh.skeleton);
  WorldPose world;
  ForwardKinematics(bvh.skeleton, bvh.motion.frame(0), &world);
  std::vector<Eigen::Vector3d> k;
  KeypointsFromPose(map, world, &k);
  const KeypointLayout& l = Halpe26();
  auto at = [&](const char* name) { return k[l.Find(name)]; };
  // Metres, Y up: head above neck above mid-hip above knees above heels.
  EXPECT_GT(at("head").y(), at("nose").y());
  EXPECT_GT(at("nose").y(), at("neck").y());
  EXPECT_GT(at("neck").y(), at("mid_hip").y());
  EXPECT_GT(at("mid_hip").y(), at("left_knee").y());
  EXPECT_GT(at("left_knee").y(), at("left_heel").y());
  EXPECT_LT(at("left_heel").y(), 0.08);
  EXPECT_LT(at("left_big_toe").y(), 0.06);
  // Ears are about a head's width apart; eyes closer.
  EXPECT_NEAR((at("left_ear") - at("right_ear")).norm(), 0.15, 0.03);
  EXPECT_NEAR((at("left_eye") - at("right_eye")).norm(), 0.064, 0.01);
  // The nose is in front of the ears, the heels behind the toes, along the body's forward.
  const Eigen::Vector3d left = (at("left_hip") - at("right_hip")).normalized();
  const Eigen::Vector3d forward = left.cross(Eigen::Vector3d::UnitY()).normalized();
  EXPECT_GT((at("nose") - 0.5 * (at("left_ear") + at("right_ear"))).dot(forward), 0.05);
  EXPECT_GT((at("left_big_toe") - at("left_heel")).dot(forward), 0.12);
  EXPECT_GT((at("right_big_toe") - at("right_heel")).dot(forward), 0.12);
  EXPECT_GT((at("left_ear") - at("right_ear")).dot(left), 0.1);
}

std::string ErrorOf(const std::string& yaml) {
  try {
    ParseKeypointMap(yaml, "map.yaml", SharedSkeleton());
  } catch (const InputError& e) {
    return e.what();
  }
  return "";
}

TEST(KeypointMap, ErrorsNameLineAndField) {
  EXPECT_EQ(ErrorOf("layout: HALPE_26\nskeleton_units: cm\nkeypoints:\n  nose: {joint: Nose}\n"),
            "map.yaml:4: keypoints.nose.joint: the skeleton has no joint 'Nose'");
  EXPECT_EQ(ErrorOf("layout: HALPE_26\nskeleton_units: cm\nkeypoints:\n  snout: {joint: Head}\n"),
            "map.yaml:4: keypoints: 'snout' is not a HALPE_26 keypoint");
  EXPECT_EQ(ErrorOf("layout: HALPE_27\nskeleton_units: cm\nkeypoints: {}\n"),
            "map.yaml:1: layout: unknown 'HALPE_27' (known: COCO_17, HALPE_26, BODY_25)");
  EXPECT_EQ(ErrorOf("layout: COCO_17\nskeleton_units: inch\nkeypoints: {}\n"),
            "map.yaml:2: skeleton_units: 'inch' is not one of m, cm, mm");
  EXPECT_NE(ErrorOf("layout: COCO_17\nskeleton_units: cm\nkeypoints:\n  nose: {joint: Head, offset: [1, 2]}\n")
                .find("map.yaml:4: keypoints.nose.offset: expected three numbers"), std::string::npos);
  EXPECT_NE(ErrorOf("layout: COCO_17\nskeleton_units: cm\nkeypoints:\n  nose: {joint: Head, offset: [1, x, 2]}\n")
                .find("keypoints.nose.offset: 'x' is not a number"), std::string::npos);
  EXPECT_NE(ErrorOf("layout: COCO_17\nskeleton_units: cm\nkeypoints:\n  nose: {joint: Head, weight: -1}\n")
                .find("weight must be positive"), std::string::npos);
  EXPECT_NE(ErrorOf("layout: COCO_17\nskeleton_units: cm\ncolour: red\nkeypoints: {}\n").find("map.yaml:3: unknown key 'colour'"),
            std::string::npos);
  EXPECT_NE(ErrorOf("layout: [COCO_17\n").find("not valid YAML"), std::string::npos);
  // Found by the fuzzer: a list where a name belongs.
  EXPECT_EQ(ErrorOf("layout: COCO_17\nskeleton_units: cm\nkeypoints:\n  nose: {joint: [Head]}\n"),
            "map.yaml:4: keypoints.nose.joint: expected a single value");
  EXPECT_EQ(ErrorOf("layout: {a: 1}\n"), "map.yaml:1: layout: expected a single value");
  EXPECT_NE(ErrorOf("layout: COCO_17\nskeleton_units: cm\nkeypoints: {}\n").find("no keypoint is bound"), std::string::npos);
}

// Inputs that once crashed the fuzzer (tests/fuzz/regressions): each now gives the InputError
// listed here, naming the file, its line and the field. A new regression file needs its entry.
TEST(KeypointMap, FuzzRegressionsAreRejectedCleanly) {
  const std::map<std::string, std::string> expected = {
      {"keypoint_map_fuzz-crash-56f8f6f538dbee88610fc0cd5eff87de9b3b7b71",
       "22: keypoints.left_knee.joint: expected a single value"},
  };
  int checked = 0;
  for (const auto& entry : std::filesystem::directory_iterator(test::SourcePath("tests/fuzz/regressions/keypoint_map"))) {
    const std::string path = entry.path().string();
    const auto it = expected.find(entry.path().filename().string());
    ASSERT_NE(it, expected.end()) << path << ": no expected outcome listed";
    try {
      ParseKeypointMap(ReadFileText(path), path, SharedSkeleton());
      ADD_FAILURE() << path << ": accepted";
    } catch (const InputError& e) {
      EXPECT_EQ(e.source(), path);
      EXPECT_EQ(std::string(e.what()), path + ":" + it->second);
    }
    ++checked;
  }
  EXPECT_EQ(checked, static_cast<int>(expected.size()));
}

TEST(KeypointMap, UnlistedKeypointsAreUnboundAndNaN) {
  const KeypointMap map = ParseKeypointMap(
      "layout: COCO_17\nskeleton_units: cm\nkeypoints:\n  left_wrist: {joint: Hand_L}\n", "m.yaml", SharedSkeleton());
  EXPECT_EQ(map.num_bound(), 1);
  WorldPose world;
  ForwardKinematics(SharedSkeleton(), ReadBvh(test::DataPath("bvh/bow_active_30f.bvh")).motion.frame(0), &world);
  std::vector<Eigen::Vector3d> k;
  KeypointsFromPose(map, world, &k);
  EXPECT_TRUE(std::isnan(k[0].x()));
  EXPECT_TRUE(k[Coco17().Find("left_wrist")].isApprox(world.position[SharedSkeleton().Find("Hand_L")] * 0.01));
}

}  // namespace
}  // namespace mocap
