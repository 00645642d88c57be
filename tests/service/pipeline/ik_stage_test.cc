#include "service/pipeline/ik_stage.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cstdio>
#include <string>
#include <vector>

#include "ik/bvh.h"
#include "ik/fk.h"
#include "ik/ik_eval.h"
#include "tests/ik/test_paths.h"

namespace mocap {
namespace {

int JointIndex(const Skeleton& s, const std::string& name) {
  for (int j = 0; j < s.num_joints(); ++j)
    if (s.name(j) == name) return j;
  ADD_FAILURE() << "no joint " << name;
  return 0;
}

// Live, a performer walks into the volume from the right: in the first 15 frames 2 to 9 of
// the 12 limb keypoints are triangulated (right arm and leg first, then the left arm; no
// torso to fit), then the whole body. The daemon's IK stage, forward only, from the bundled
// rest pose: every frame gets a pose that fits the keypoints it had, and the joints they leave
// free are marked with a low confidence.
TEST(IkStage, PerformerEnteringTheVolumeGetsAPoseOnEveryFrame) {
  const Bvh clip = ReadBvh(test::DataPath("bvh/walk_turn_left_90f.bvh"));
  const Bvh rest = ReadBvh(test::ShippedDataPath("clips/walk_normal.bvh"));
  const Skeleton& s = clip.skeleton;
  const KeypointMap map =
      LoadKeypointMap(test::ShippedDataPath("keypoint_maps/bandai_namco_halpe26.yaml"), s);
  std::vector<Eigen::Vector3d> keypoints;
  std::vector<double> weights;
  SynthesizeKeypoints(s, clip.motion, map, {0.01, 0.0, 7}, &keypoints, &weights);
  // Somewhere else in the volume, facing elsewhere than the rest pose.
  const Eigen::Matrix3d turn = Eigen::AngleAxisd(1.8, Eigen::Vector3d::UnitY()).toRotationMatrix();
  for (Eigen::Vector3d& p : keypoints) p = turn * p + Eigen::Vector3d(1.5, 0, -2.0);
  const size_t n = map.bindings.size();
  const char* const entering[] = {"right_wrist",   "right_elbow", "right_shoulder",
                                  "right_hip",     "right_knee",  "right_ankle",
                                  "left_shoulder", "left_elbow",  "left_wrist"};

  IkStage stage(s, map, IkConfig{}, Span<const double>(rest.motion.frame(0), s.num_channels()));
  const int hips = JointIndex(s, "Hips"), lower_arm_r = JointIndex(s, "LowerArm_R"),
            upper_leg_l = JointIndex(s, "UpperLeg_L"), foot_l = JointIndex(s, "Foot_L"),
            head = JointIndex(s, "Head");
  std::vector<double> out(s.num_channels());
  WorldPose world;
  std::vector<Eigen::Vector3d> fitted;
  double sum_mm = 0;
  int count = 0;
  for (int f = 0; f < 30; ++f) {
    std::vector<double> w(weights.begin() + f * n, weights.begin() + (f + 1) * n);
    if (f < 15) {
      std::fill(w.begin(), w.end(), 0.0);
      for (int i = 0; i < 2 + 7 * f / 14; ++i) w[map.layout->Find(entering[i])] = 1.0;
    }
    const Span<const Eigen::Vector3d> points(keypoints.data() + f * n, n);
    const IkStageResult r = stage.Solve(points, w, out);
    ASSERT_TRUE(r.ok) << "frame " << f << ": " << r.status;
    EXPECT_EQ(r.partial, f < 15) << f;
    const Span<const double> confidence = stage.joint_confidence();
    ASSERT_EQ(confidence.size(), static_cast<size_t>(s.num_joints()));
    EXPECT_EQ(confidence[lower_arm_r], 1.0) << f;
    for (int j : {hips, upper_leg_l, foot_l, head})
      EXPECT_EQ(confidence[j], f < 15 ? 0.1 : 1.0) << f << " " << s.name(j);
    if (f >= 15) continue;
    ForwardKinematics(s, out.data(), &world);
    KeypointsFromPose(map, world, &fitted);
    for (size_t k = 0; k < n; ++k) {
      if (w[k] <= 0) continue;
      const double d_mm = 1000 * (fitted[k] - points[k]).norm();
      EXPECT_LT(d_mm, 30.0) << "frame " << f << " " << map.layout->keypoints[k];
      sum_mm += d_mm;
      ++count;
    }
  }
  std::printf("entering: fitted keypoints %.1f mm from the given ones (1 cm noise)\n",
              sum_mm / count);
  RecordProperty("entering_fit_mm", std::to_string(sum_mm / count));
}

}  // namespace
}  // namespace mocap
