#include "capture/synthetic_rig.h"

#include <gtest/gtest.h>
#include <Eigen/Geometry>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <functional>
#include <map>

#include "capture/frame_assembler.h"
#include "capture/triangulation.h"
#include "ik/bvh.h"
#include "ik/fk.h"
#include "ik/input_error.h"
#include "ik/resample.h"
#include "tests/capture/test_util.h"
#include "tests/capture/turned_world.h"
#include "tests/ik/test_paths.h"

namespace mocap {
namespace {

constexpr double kPi = 3.14159265358979323846;

SynthMotion Motion(const std::string& bvh) {
  return LoadSynthMotion(test::DataPath("bvh/" + bvh),
                         test::ShippedDataPath("keypoint_maps/bandai_namco_halpe26.yaml"));
}

SyntheticRig MakeRig(const SyntheticRigConfig& config, bool distractor = true) {
  std::optional<SynthMotion> other;
  if (distractor) other = Motion("bow_active_30f.bvh");
  return SyntheticRig(Motion("walk_turn_left_90f.bvh"), std::move(other), config);
}

FrameSet AsSet(const SynthFrame& f) {
  FrameSet set;
  set.frame_number = f.frame_number;
  set.views = f.views;
  set.present = f.delivered;
  set.num_present = 0;
  for (uint8_t d : f.delivered) set.num_present += d;
  return set;
}

TEST(SyntheticRig, AClipWithNoFramesIsRefusedNamingTheFile) {
  const std::string text = ReadFileText(test::DataPath("bvh/walk_turn_left_90f.bvh"));
  const std::string path = ::testing::TempDir() + "/rig_no_frames.bvh";
  { std::ofstream(path) << text.substr(0, text.find("Frames:")) << "Frames: 0\nFrame Time: 0.0333333\n"; }
  try {
    LoadSynthMotion(path, test::ShippedDataPath("keypoint_maps/bandai_namco_halpe26.yaml"));
    FAIL() << "accepted";
  } catch (const InputError& e) {
    EXPECT_EQ(e.source(), path);
    EXPECT_NE(std::string(e.what()).find("no frames"), std::string::npos) << e.what();
  }
}

TEST(SyntheticRig, BuildsARingLookingAtTheVolume) {
  SyntheticRigConfig config;
  config.ring.centre_m = Eigen::Vector3d(2.0, 0.0, -1.0);
  const SyntheticRig rig = MakeRig(config);
  ASSERT_EQ(rig.rig().size(), 8);
  EXPECT_EQ(rig.rig().cameras[0].name, "cam_01");
  EXPECT_EQ(rig.rig().cameras[7].name, "cam_08");
  EXPECT_GE(rig.radius_m(), 4.0);
  for (const Camera& c : rig.rig().cameras) {
    EXPECT_EQ(c.width, 1920);
    EXPECT_EQ(c.height, 1080);
    EXPECT_LT(c.distortion[0], 0.0);  // mild barrel
    EXPECT_GT(c.distortion[0], -0.2);
    const Eigen::Vector3d centre = c.Centre();
    EXPECT_NEAR(std::hypot(centre.x() - 2.0, centre.z() + 1.0), rig.radius_m(), 1e-9);
    // The volume centre (at the target height) projects to the principal point.
    const Eigen::Vector2d px = ProjectPoint(c, Eigen::Vector3d(2.0, 1.0, -1.0));
    EXPECT_NEAR(px.x(), c.cx, 1e-6);
    EXPECT_NEAR(px.y(), c.cy, 1e-6);
  }
}

TEST(SyntheticRig, PlacesTheSubjectsMeanRootAtTheVolumeCentre) {
  SyntheticRigConfig config;
  config.ring.centre_m = Eigen::Vector3d(0.5, 0.0, 0.25);
  config.noise = SynthNoiseConfig::None();
  config.loop = false;
  SyntheticRig rig = MakeRig(config);
  const Skeleton& s = rig.skeleton();
  const int hips = s.Find("Hips");
  const KeypointMap& map = rig.subject().map;
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  SynthFrame f;
  WorldPose world;
  std::vector<Eigen::Vector3d> keypoints;
  int n = 0;
  while (rig.Next(&f)) {
    ForwardKinematics(s, f.channels.data(), &world);
    mean += world.position[hips] * map.skeleton_unit_m;
    ++n;
    // The ground truth is self-consistent: FK of the channels gives the 3D keypoints.
    KeypointsFromPose(map, world, &keypoints);
    for (size_t k = 0; k < keypoints.size(); ++k)
      EXPECT_LT((keypoints[k] - f.keypoints_m[k]).norm(), 1e-9);
  }
  EXPECT_EQ(n, rig.clip_frames());
  mean /= n;
  EXPECT_NEAR(mean.x(), 0.5, 1e-9);
  EXPECT_NEAR(mean.z(), 0.25, 1e-9);
  EXPECT_GT(mean.y(), 0.8);  // the hips stay at hip height: only horizontal moves
}

// Four cameras of a studio, not a ring: on one side of the volume, at unequal distances and
// heights, every one looking at `target`.
Rig StudioRig(const Eigen::Vector3d& target) {
  RingRigConfig ring;
  ring.num_cameras = 2;  // the first of each ring
  Rig rig;
  const double angles_deg[] = {-70, -25, 25, 70}, radii_m[] = {5.0, 5.5, 5.5, 5.0},
               heights_m[] = {2.0, 2.6, 2.6, 2.0};
  for (int i = 0; i < 4; ++i) {
    ring.radius_m = radii_m[i];
    ring.camera_height_m = heights_m[i];
    ring.target_height_m = target.y();
    ring.centre_m = Eigen::Vector3d(target.x(), 0, target.z());
    ring.first_angle_deg = angles_deg[i];
    rig.cameras.push_back(MakeRingRig(ring).cameras[0]);
  }
  return rig;
}

TEST(SyntheticRig, ACalibratedRigFilmsThePerformerWhereItsCamerasLook) {
  const Eigen::Vector3d target(0.3, 1.0, -0.2);
  const Rig studio = StudioRig(target);
  const Eigen::Vector3d centre = RigVolumeCentre(studio);
  EXPECT_NEAR(centre.x(), 0.3, 1e-9);
  EXPECT_NEAR(centre.y(), 0.0, 1e-12);
  EXPECT_NEAR(centre.z(), -0.2, 1e-9);
  SyntheticRigConfig config;
  config.cameras = studio;
  config.noise = SynthNoiseConfig::None();
  config.loop = false;
  SyntheticRig rig = MakeRig(config);
  ASSERT_EQ(rig.rig().size(), 4);
  for (int c = 0; c < 4; ++c)
    EXPECT_LT((rig.rig().cameras[c].Centre() - studio.cameras[c].Centre()).norm(), 1e-12);
  EXPECT_LT((rig.performer_place_m(0) - centre).norm(), 1e-9);
  // Every camera sees the performer: exact keypoints triangulate back to the truth.
  SynthFrame f;
  ASSERT_TRUE(rig.Next(&f));
  for (int c = 0; c < 4; ++c) {
    int detected = 0;
    for (const Keypoint2D& k : f.views[c].person(0)) detected += k.detected();
    EXPECT_GE(detected, 20) << "camera " << c;
  }
}

using test::TurnedWorld;

TEST(SyntheticRig, ACalibrationThatIsNotYUpIsRefused) {
  // The same studio in a z-up world (the floor z = 0).
  const Rig z_up =
      TurnedWorld(StudioRig(Eigen::Vector3d(0.3, 1.0, -0.2)),
                  Eigen::AngleAxisd(kPi / 2, Eigen::Vector3d::UnitX()).toRotationMatrix());
  try {
    RigVolumeCentre(z_up);
    FAIL() << "a z-up rig was taken";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("y up"), std::string::npos) << e.what();
  }
  Rig one;
  one.cameras.push_back(z_up.cameras[0]);
  EXPECT_THROW(RigVolumeCentre(one), InputError);
}

TEST(SyntheticRig, ACalibrationInAZUpOrYDownWorldIsTurnedYUp) {
  const Rig studio = StudioRig(Eigen::Vector3d(0.3, 1.0, -0.2));
  std::string up;
  const Rig same = YUpRig(studio, &up);
  EXPECT_EQ(up, "+y");
  for (int c = 0; c < 4; ++c)
    EXPECT_LT((same.cameras[c].Centre() - studio.cameras[c].Centre()).norm(), 1e-12);

  // Z up (Pose2Sim's and most floor calibrations): turned back, it is the studio.
  const Rig z_up =
      TurnedWorld(studio, Eigen::AngleAxisd(kPi / 2, Eigen::Vector3d::UnitX()).toRotationMatrix());
  const Rig from_z = YUpRig(z_up, &up);
  EXPECT_EQ(up, "+z");
  for (int c = 0; c < 4; ++c) {
    EXPECT_LT((from_z.cameras[c].Centre() - studio.cameras[c].Centre()).norm(), 1e-9) << c;
    EXPECT_LT((from_z.cameras[c].Rotation() - studio.cameras[c].Rotation()).norm(), 1e-9) << c;
  }
  EXPECT_LT((RigVolumeCentre(from_z) - RigVolumeCentre(studio)).norm(), 1e-9);

  // Y down: the cameras stand at their heights above the floor, as far from the volume's
  // centre as in the studio (the turn back may leave a turn about the vertical).
  const Rig y_down = YUpRig(
      TurnedWorld(studio, Eigen::AngleAxisd(kPi, Eigen::Vector3d::UnitX()).toRotationMatrix()),
      &up);
  EXPECT_EQ(up, "-y");
  const Eigen::Vector3d centre = RigVolumeCentre(y_down), studio_centre = RigVolumeCentre(studio);
  for (int c = 0; c < 4; ++c) {
    EXPECT_NEAR(y_down.cameras[c].Centre().y(), studio.cameras[c].Centre().y(), 1e-9) << c;
    EXPECT_NEAR((y_down.cameras[c].Centre() - centre).norm(),
                (studio.cameras[c].Centre() - studio_centre).norm(), 1e-9)
        << c;
  }

  // Half the cameras upside down: no axis is up on average.
  Rig rolled = studio;
  const Eigen::Matrix3d roll = Eigen::AngleAxisd(kPi, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  for (int c : {0, 1}) {  // about its optical axis, where it stands
    Camera& camera = rolled.cameras[c];
    SetRotation(roll * camera.Rotation(), &camera);
    camera.translation_m = roll * camera.translation_m;
  }
  try {
    YUpRig(rolled, &up);
    FAIL() << "a rig with no axis up was taken";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("no axis"), std::string::npos) << e.what();
  }
}

TEST(SyntheticRig, ACalibrationFileIsTurnedYUpOrRefusedByName) {
  Rig studio = StudioRig(Eigen::Vector3d(0.3, 1.0, -0.2));
  for (int c = 0; c < 4; ++c) studio.cameras[c].name = "cam_" + std::to_string(c + 1);
  const std::string path = ::testing::TempDir() + "/synthetic_rig_calibration.toml";
  WriteCalibration(
      path,
      TurnedWorld(studio, Eigen::AngleAxisd(kPi / 2, Eigen::Vector3d::UnitX()).toRotationMatrix()));
  std::string up;
  const Rig read = ReadSyntheticRigCalibration(path, &up);
  EXPECT_EQ(up, "+z");
  ASSERT_EQ(read.size(), 4);
  for (int c = 0; c < 4; ++c)
    EXPECT_LT((read.cameras[c].Centre() - studio.cameras[c].Centre()).norm(), 1e-6) << c;
  // More cameras than the pipeline takes.
  Rig many;
  for (int c = 0; c < 33; ++c) {
    many.cameras.push_back(studio.cameras[c % 4]);
    many.cameras.back().name = "cam_" + std::to_string(c + 1);
  }
  WriteCalibration(path, many);
  try {
    ReadSyntheticRigCalibration(path, &up);
    FAIL() << "33 cameras were taken";
  } catch (const InputError& e) {
    EXPECT_EQ(e.source(), path);
    EXPECT_NE(std::string(e.what()).find("at most 32"), std::string::npos) << e.what();
  }
  // One camera: refused by the file's name, not the rig's.
  many.cameras.resize(1);
  WriteCalibration(path, many);
  try {
    ReadSyntheticRigCalibration(path, &up);
    FAIL() << "one camera was taken";
  } catch (const InputError& e) {
    EXPECT_EQ(e.source(), path);
  }
}

TEST(SyntheticRig, ExactFramesTriangulateToTheGroundTruth) {
  SyntheticRigConfig config;
  config.noise = SynthNoiseConfig::None();
  SyntheticRig rig = MakeRig(config);
  Triangulator t(rig.rig(), rig.layout());
  SynthFrame f;
  KeypointFrame3D out;
  for (int i = 0; i < 30; ++i) {
    ASSERT_TRUE(rig.Next(&f));
    t.Triangulate(AsSet(f), &out);
    for (int k = 0; k < rig.layout().size(); ++k) {
      ASSERT_TRUE(out.keypoints[k].valid()) << k;
      EXPECT_LT((out.keypoints[k].position_m - f.keypoints_m[k]).norm(), 1e-4)
          << "frame " << i << " keypoint " << k;
    }
  }
}

void ExpectSameFrame(const SynthFrame& a, const SynthFrame& b) {
  ASSERT_EQ(a.views.size(), b.views.size());
  EXPECT_EQ(a.delivered, b.delivered);
  EXPECT_EQ(a.corruption, b.corruption);
  for (size_t c = 0; c < a.views.size(); ++c) {
    EXPECT_EQ(a.views[c].arrival_time_ns, b.views[c].arrival_time_ns);
    ASSERT_EQ(a.views[c].keypoints.size(), b.views[c].keypoints.size());
    for (size_t k = 0; k < a.views[c].keypoints.size(); ++k) {
      EXPECT_EQ(a.views[c].keypoints[k].x, b.views[c].keypoints[k].x);
      EXPECT_EQ(a.views[c].keypoints[k].y, b.views[c].keypoints[k].y);
      EXPECT_EQ(a.views[c].keypoints[k].confidence, b.views[c].keypoints[k].confidence);
    }
  }
}

TEST(SyntheticRig, SameSeedSameFramesOtherSeedOtherFrames) {
  SyntheticRigConfig config;
  config.seed = 1234;
  config.noise.spike_rate = 0.1;
  config.noise.swap_prob = 0.05;
  config.noise.distractor_visible = true;
  SyntheticRig a = MakeRig(config), b = MakeRig(config);
  config.seed = 1235;
  SyntheticRig c = MakeRig(config);
  SynthFrame fa, fb, fc;
  int differ = 0;
  for (int i = 0; i < 120; ++i) {  // past the end of the clip: looping
    ASSERT_TRUE(a.Next(&fa));
    ASSERT_TRUE(b.Next(&fb));
    ASSERT_TRUE(c.Next(&fc));
    ExpectSameFrame(fa, fb);
    differ += fa.views[0].keypoints[0].x != fc.views[0].keypoints[0].x;
  }
  EXPECT_GT(differ, 100);
}

TEST(SyntheticRig, AddingACameraLeavesTheOthersDrawsAlone) {
  SyntheticRigConfig config;
  config.seed = 99;
  config.noise.spike_rate = 0.0;
  config.noise.swap_prob = 0.05;
  config.noise.dropout_prob = 0.1;
  config.noise.frame_drop_prob = 0.1;
  SyntheticRig eight = MakeRig(config);
  config.ring.num_cameras = 9;
  SyntheticRig nine = MakeRig(config);
  SynthFrame f8, f9;
  const int K = eight.layout().size();
  int dropouts = 0;
  for (int i = 0; i < 60; ++i) {
    ASSERT_TRUE(eight.Next(&f8));
    ASSERT_TRUE(nine.Next(&f9));
    for (int c = 0; c < 8; ++c) {
      EXPECT_EQ(f8.delivered[c], f9.delivered[c]);
      EXPECT_EQ(f8.views[c].arrival_time_ns, f9.views[c].arrival_time_ns);
      for (int k = 0; k < K; ++k) {
        const uint8_t a = f8.corruption[c * K + k], b = f9.corruption[c * K + k];
        EXPECT_EQ(a & kSynthSwapped, b & kSynthSwapped);
        if (!((a | b) & kSynthOutOfImage)) {
          EXPECT_EQ(a & kSynthDropout, b & kSynthDropout);
        }
        dropouts += (a & kSynthDropout) != 0;
      }
    }
  }
  EXPECT_GT(dropouts, 100);
}

TEST(SyntheticRig, PixelNoiseGrowsWithDistanceAndConfidenceFollowsIt) {
  SyntheticRigConfig config = {};
  config.noise = SynthNoiseConfig::None();
  config.noise.pixel_sigma_px = 1.5;
  config.noise.sigma_spread = 0.4;
  SyntheticRig rig = MakeRig(config, false);
  SynthFrame f;
  double sum2 = 0.0;
  int n = 0;
  std::vector<std::pair<double, double>> confidence_error;  // (confidence, error / expected sigma)
  for (int i = 0; i < 90; ++i) {
    ASSERT_TRUE(rig.Next(&f));
    for (int c = 0; c < rig.rig().size(); ++c) {
      const Camera& cam = rig.rig().cameras[c];
      for (int k = 0; k < rig.layout().size(); ++k) {
        const Keypoint2D& kp = f.views[c].person(0)[k];
        if (!kp.detected()) continue;
        const Eigen::Vector3d q = cam.Rotation() * f.keypoints_m[k] + cam.translation_m;
        const double nominal = 1.5 * q.z() / rig.radius_m();
        const Eigen::Vector2d clean = ProjectPoint(cam, f.keypoints_m[k]);
        const Eigen::Vector2d e(kp.x - clean.x(), kp.y - clean.y());
        sum2 += e.squaredNorm() / (nominal * nominal);
        n += 2;
        confidence_error.emplace_back(kp.confidence, e.norm() / nominal);
      }
    }
  }
  // Per axis, error / (sigma * depth / radius) has variance E[exp(2 * 0.4 * N)] = exp(0.32).
  EXPECT_NEAR(std::sqrt(sum2 / n), std::exp(0.16), 0.03);
  // Low-confidence keypoints are the noisy ones.
  std::sort(confidence_error.begin(), confidence_error.end());
  const size_t half = confidence_error.size() / 2;
  double low = 0.0, high = 0.0;
  for (size_t i = 0; i < half; ++i) low += confidence_error[i].second;
  for (size_t i = half; i < confidence_error.size(); ++i) high += confidence_error[i].second;
  EXPECT_GT(low / half, 1.3 * high / (confidence_error.size() - half));
}

// Median confidence of the subject's detected keypoints over 30 frames at `noise_px`.
double MedianConfidence(double noise_px) {
  SyntheticRigConfig config = {};
  config.noise = SynthNoiseConfig::None();
  config.noise.pixel_sigma_px = noise_px;
  config.noise.sigma_spread = 0.3;
  SyntheticRig rig = MakeRig(config, false);
  SynthFrame f;
  std::vector<float> confidences;
  for (int i = 0; i < 30; ++i) {
    EXPECT_TRUE(rig.Next(&f));
    for (const CameraFrame2D& view : f.views)
      for (const Keypoint2D& kp : view.person(0))
        if (kp.detected()) confidences.push_back(kp.confidence);
  }
  std::nth_element(confidences.begin(), confidences.begin() + confidences.size() / 2,
                   confidences.end());
  return confidences[confidences.size() / 2];
}

TEST(SyntheticRig, ADetectorsUsualErrorReportsTheSameConfidenceAtAnyNoiseLevel) {
  // From 2 px up the confidence scale grows with the noise: an 8 px rig (a 4K image, say) is
  // as confident as a 2 px one, not all below the pipeline's min_confidence (0.3).
  const double at2 = MedianConfidence(2.0), at8 = MedianConfidence(8.0);
  EXPECT_GT(at2, 0.6);
  EXPECT_NEAR(at8, at2, 0.05);
  // Below 2 px the scale stays 3 px: less noise, more confidence.
  EXPECT_GT(MedianConfidence(1.0), at2 + 0.05);
  SynthNoiseConfig n;
  n.pixel_sigma_px = 8.0;
  EXPECT_DOUBLE_EQ(n.confidence_sigma(), 12.0);
  n.confidence_sigma_px = 3.0;  // set: used as it is
  EXPECT_DOUBLE_EQ(n.confidence_sigma(), 3.0);
}

TEST(SyntheticRig, DropoutsFrameDropsAndArrivalJitter) {
  SyntheticRigConfig config;
  config.noise = SynthNoiseConfig::None();
  config.noise.dropout_prob = 0.05;
  config.noise.frame_drop_prob = 0.02;
  config.noise.latency_ms = 8.0;
  config.noise.jitter_ms = 3.0;
  config.start_time_ns = 1'700'000'000'000'000'000;
  SyntheticRig rig = MakeRig(config, false);
  SynthFrame f;
  int64_t keypoints = 0, dropouts = 0, views = 0, drops = 0;
  double latency_sum = 0.0;
  for (int i = 0; i < 900; ++i) {
    ASSERT_TRUE(rig.Next(&f));
    EXPECT_EQ(f.frame_number, i);
    EXPECT_EQ(f.clip_frame, i % 90);
    EXPECT_EQ(f.capture_time_ns, config.start_time_ns + std::llround(i * rig.frame_time_s() * 1e9));
    for (int c = 0; c < 8; ++c) {
      ++views;
      drops += !f.delivered[c];
      const int64_t latency = f.views[c].arrival_time_ns - f.capture_time_ns;
      EXPECT_GE(latency, 0);
      latency_sum += latency * 1e-6;
      for (int k = 0; k < 26; ++k) {
        const uint8_t flags = f.corruption[c * 26 + k];
        if (flags & kSynthOutOfImage) continue;
        ++keypoints;
        dropouts += (flags & kSynthDropout) != 0;
        EXPECT_EQ(f.views[c].person(0)[k].detected(), !(flags & kSynthDropout));
      }
    }
  }
  EXPECT_NEAR(static_cast<double>(dropouts) / keypoints, 0.05, 0.005);
  EXPECT_NEAR(static_cast<double>(drops) / views, 0.02, 0.006);
  EXPECT_NEAR(latency_sum / views, 8.0, 0.2);
}

TEST(SyntheticRig, SwapsExchangeLeftAndRightInOneView) {
  SyntheticRigConfig config;
  config.noise = SynthNoiseConfig::None();
  config.noise.swap_prob = 0.05;
  SyntheticRig rig = MakeRig(config, false);
  const KeypointLayout& l = rig.layout();
  SynthFrame f;
  int swapped_views = 0;
  for (int i = 0; i < 300; ++i) {
    ASSERT_TRUE(rig.Next(&f));
    for (int c = 0; c < 8; ++c) {
      const auto [left, right] = l.left_right[0];
      if (!(f.corruption[c * 26 + left] & kSynthSwapped)) continue;
      ++swapped_views;
      const Keypoint2D& kp = f.views[c].person(0)[left];
      if (!kp.detected()) continue;
      const Eigen::Vector2d right_px = ProjectPoint(rig.rig().cameras[c], f.keypoints_m[right]);
      EXPECT_LT((Eigen::Vector2d(kp.x, kp.y) - right_px).norm(), 1e-3);
      for (int k = 0; k < 26; ++k) {
        EXPECT_EQ((f.corruption[c * 26 + k] & kSynthSwapped) != 0, l.Mirror(k) != k);
      }
    }
  }
  EXPECT_GT(swapped_views, 20);
}

TEST(SyntheticRig, SpikesTakeALimbFromTheDistractor) {
  SyntheticRigConfig config;
  config.noise = SynthNoiseConfig::None();
  config.noise.spike_rate = 0.02;
  SyntheticRig rig = MakeRig(config);
  SynthFrame f;
  const int K = 26;
  // Run lengths of the spike flag on the first keypoint of each limb in each view.
  std::vector<int> run(8 * K, 0);
  std::vector<int> runs;
  int spiked_keypoints = 0, moved = 0;
  for (int i = 0; i < 12000; ++i) {
    ASSERT_TRUE(rig.Next(&f));
    EXPECT_LE(f.active_spikes, 3);
    int views_with_spike = 0;
    for (int c = 0; c < 8; ++c) {
      bool any = false;
      for (int k = 0; k < K; ++k) {
        const bool spike = f.corruption[c * K + k] & kSynthSpike;
        any |= spike;
        if (spike) {
          ++run[c * K + k];
          ++spiked_keypoints;
          const Keypoint2D& kp = f.views[c].person(0)[k];
          if (kp.detected()) {  // the distractor's point: mostly far from the subject's
            const Eigen::Vector2d subject_px = ProjectPoint(rig.rig().cameras[c], f.keypoints_m[k]);
            moved += (Eigen::Vector2d(kp.x, kp.y) - subject_px).norm() > 20.0;
          }
        } else if (run[c * K + k] > 0) {
          if (k == Halpe26().Find("left_wrist")) runs.push_back(run[c * K + k]);
          run[c * K + k] = 0;
        }
      }
      views_with_spike += any;
    }
    EXPECT_LE(views_with_spike, 3 * 2);  // at most 3 spikes of at most 2 views each
  }
  ASSERT_GT(runs.size(), 30u);
  double mean = 0.0;
  for (int r : runs) mean += r;
  mean /= runs.size();
  // Durations |N(0, 16)|, at least one frame: mean 16 * sqrt(2 / pi) = 12.8 frames.
  EXPECT_NEAR(mean, 12.8, 2.5);
  // (Where the distractor stands behind the subject its limb can project onto the subject's.)
  EXPECT_GT(moved, 0.9 * spiked_keypoints);
}

TEST(SyntheticRig, VisibleDistractorIsASecondPerson) {
  SyntheticRigConfig config;
  config.noise = SynthNoiseConfig::None();
  config.noise.distractor_visible = true;
  SyntheticRig rig = MakeRig(config);
  SynthFrame f;
  ASSERT_TRUE(rig.Next(&f));
  for (const CameraFrame2D& v : f.views) {
    ASSERT_EQ(v.num_people, 2);
    EXPECT_EQ(v.track_ids, (std::vector<int32_t>{1, 2}));
  }
}

TEST(SyntheticRig, DistractorWalksBesideTheSubject) {
  SyntheticRigConfig config;
  config.noise = SynthNoiseConfig::None();
  config.noise.distractor_visible = true;
  SyntheticRig rig(Motion("walk_turn_left_90f.bvh"), Motion("walk_turn_left_90f.bvh"), config);
  Triangulator t(rig.rig(), rig.layout());
  const int mid_hip = rig.layout().Find("mid_hip");
  SynthFrame f;
  KeypointFrame3D out;
  for (int i = 0; i < 90; ++i) {
    ASSERT_TRUE(rig.Next(&f));
    FrameSet set = AsSet(f);
    for (CameraFrame2D& v : set.views) {  // keep only the distractor (person 1)
      for (int k = 0; k < rig.layout().size(); ++k) v.person(0)[k] = v.person(1)[k];
      v.Resize(&rig.layout(), 1);
    }
    t.Triangulate(set, &out);
    ASSERT_TRUE(out.keypoints[mid_hip].valid());
    Eigen::Vector3d d = out.keypoints[mid_hip].position_m - f.keypoints_m[mid_hip];
    d.y() = 0.0;
    EXPECT_NEAR(d.norm(), 1.5, 0.3) << "frame " << i;  // the default side offset, give or take the pose
  }
}

TEST(SyntheticRig, StopsAtTheEndUnlessLooping) {
  SyntheticRigConfig config;
  config.loop = false;
  SyntheticRig rig = MakeRig(config);
  SynthFrame f;
  int n = 0;
  while (rig.Next(&f)) ++n;
  EXPECT_EQ(n, 90);
  EXPECT_FALSE(rig.Next(&f));
}

TEST(SyntheticRig, DefaultPlaysTheBundledWalkForever) {
  SyntheticRig rig = SyntheticRig::Default(MOCAP_DATA_DIR);
  EXPECT_EQ(rig.layout().name, "HALPE_26");
  SynthFrame f;
  for (int i = 0; i < rig.clip_frames() + 5; ++i) ASSERT_TRUE(rig.Next(&f));
  EXPECT_EQ(f.clip_frame, 4);
  EXPECT_EQ(f.frame_number, rig.clip_frames() + 4);
}

// The live path end to end: views in arrival order (jitter, drops) -> assembler -> triangulator.
TEST(SyntheticRig, StreamAssemblesAndTriangulates) {
  SyntheticRigConfig config;
  config.seed = 5;
  config.noise.frame_drop_prob = 0.05;
  config.noise.jitter_ms = 12.0;  // enough to reorder frames now and then
  SyntheticRig rig = MakeRig(config);
  FrameAssemblerConfig ac;
  ac.num_cameras = rig.rig().size();
  ac.frame_period_ns = rig.frame_period_ns();
  FrameAssembler assembler(ac);
  Triangulator triangulator(rig.rig(), rig.layout());
  std::vector<std::pair<int64_t, CameraFrame2D>> in_flight;
  std::map<int64_t, std::vector<Eigen::Vector3d>> truth;
  SynthFrame f;
  FrameSet set;
  KeypointFrame3D out;
  int sets = 0, partial = 0, dropped_views = 0;
  double error_sum = 0.0;
  int errors = 0;
  auto pop_all = [&](int64_t now) {
    while (assembler.Pop(now, &set)) {
      ++sets;
      partial += !set.complete();
      triangulator.Triangulate(set, &out);
      const std::vector<Eigen::Vector3d>& t = truth.at(set.frame_number);
      for (size_t k = 0; k < t.size(); ++k) {
        if (!out.keypoints[k].valid()) continue;
        error_sum += (out.keypoints[k].position_m - t[k]).norm();
        ++errors;
      }
    }
  };
  for (int i = 0; i < 300; ++i) {
    ASSERT_TRUE(rig.Next(&f));
    truth[f.frame_number] = f.keypoints_m;
    for (int c = 0; c < rig.rig().size(); ++c) {
      if (f.delivered[c]) {
        in_flight.emplace_back(f.views[c].arrival_time_ns, f.views[c]);
      } else {
        ++dropped_views;
      }
    }
    // Deliver everything that arrived before the next frame's capture, in arrival order.
    std::sort(in_flight.begin(), in_flight.end(),
              [](const auto& a, const auto& b) { return a.first < b.first; });
    const int64_t next_capture = f.capture_time_ns + rig.frame_period_ns();
    size_t delivered = 0;
    for (; delivered < in_flight.size() && in_flight[delivered].first < next_capture; ++delivered) {
      assembler.Push(in_flight[delivered].second, in_flight[delivered].first);
      pop_all(in_flight[delivered].first);
    }
    in_flight.erase(in_flight.begin(), in_flight.begin() + delivered);
    pop_all(next_capture);
  }
  for (const auto& [arrival, view] : in_flight) assembler.Push(view, arrival);
  while (assembler.Flush(&set)) ++sets;
  const AssemblerStats& s = assembler.stats();
  EXPECT_GE(sets, 299);
  EXPECT_EQ(s.late + s.duplicate + s.overflow + s.invalid, 0u);
  EXPECT_GT(dropped_views, 60);
  EXPECT_GE(static_cast<int>(s.missing), dropped_views);  // every dropped view missing from its set
  EXPECT_GT(partial, 40);
  EXPECT_LT(error_sum / errors, 0.012);  // mean 3D error under 12 mm with the default noise
}

// --- The realistic detector --------------------------------------------------------------

// The subject's walk resampled to `fps` (the rig films at the clip's rate).
SynthMotion WalkAt(double fps) {
  SynthMotion m = Motion("walk_turn_left_90f.bvh");
  m.bvh.motion = ResampleMotion(m.bvh.skeleton, m.bvh.motion, fps);
  return m;
}

int Find(const KeypointLayout& l, const std::string& name) {
  const auto it = std::find(l.keypoints.begin(), l.keypoints.end(), name);
  return it == l.keypoints.end() ? -1 : static_cast<int>(it - l.keypoints.begin());
}

// The 12 limb keypoints: shoulders, elbows, wrists, hips, knees, ankles.
std::vector<int> LimbKeypoints(const KeypointLayout& l) {
  std::vector<int> out;
  for (const char* side : {"left_", "right_"})
    for (const char* part : {"shoulder", "elbow", "wrist", "hip", "knee", "ankle"})
      out.push_back(Find(l, std::string(side) + part));
  return out;
}

// The person's image height in a view: vertical extent of the exact projections.
double HeightPx(const Camera& cam, const std::vector<Eigen::Vector3d>& points) {
  double lo = 1e300, hi = -1e300;
  for (const Eigen::Vector3d& p : points) {
    if (!p.allFinite() || (cam.Rotation() * p + cam.translation_m).z() <= 0) continue;
    const double y = ProjectPoint(cam, p).y();
    lo = std::min(lo, y);
    hi = std::max(hi, y);
  }
  return hi - lo;
}

double Median(std::vector<double> v) {
  if (v.empty()) return NAN;
  std::nth_element(v.begin(), v.begin() + v.size() / 2, v.end());
  return v[v.size() / 2];
}

// Lag-`lag` autocorrelation of a series (NaN: missing), its mean removed.
double Autocorrelation(const std::vector<double>& x, int lag) {
  double mean = 0;
  int n = 0;
  for (double v : x)
    if (std::isfinite(v)) mean += v, ++n;
  if (n < 10) return NAN;
  mean /= n;
  double num = 0, den = 0;
  for (size_t t = 0; t < x.size(); ++t) {
    if (!std::isfinite(x[t])) continue;
    den += (x[t] - mean) * (x[t] - mean);
    if (t >= static_cast<size_t>(lag) && std::isfinite(x[t - lag]))
      num += (x[t] - mean) * (x[t - lag] - mean);
  }
  return den > 0 ? num / den : NAN;
}

// What the real take's figures are: each view's detection against the point triangulated from
// the other views, reprojected; per (view, limb keypoint) series over time.
struct LeaveOneOut {
  std::vector<double> residual_frac;                   // |residual| / image height, all
  std::map<int, std::vector<double>> per_keypoint;     // keypoint -> |residual| / height
  std::vector<std::vector<double>> series;             // (view, keypoint, axis) -> px over time
};

LeaveOneOut MeasureLeaveOneOut(SyntheticRig* rig, int frames) {
  const int C = rig->rig().size();
  const std::vector<int> limbs = LimbKeypoints(rig->layout());
  TriangulatorConfig tc;
  tc.min_confidence = 0.0;
  tc.max_reprojection_error_px = 1e9;  // plain DLT of the other views, as measured on the take
  std::vector<std::unique_ptr<Triangulator>> triangulators;
  for (int c = 0; c < C; ++c)
    triangulators.push_back(std::make_unique<Triangulator>(rig->rig(), rig->layout(), tc));
  LeaveOneOut out;
  out.series.assign(static_cast<size_t>(C) * limbs.size() * 2, std::vector<double>(frames, NAN));
  SynthFrame f;
  KeypointFrame3D points;
  for (int t = 0; t < frames; ++t) {
    EXPECT_TRUE(rig->Next(&f));
    for (int c = 0; c < C; ++c) {
      if (!f.delivered[c]) continue;
      FrameSet set = AsSet(f);
      set.present[c] = 0;
      --set.num_present;
      triangulators[c]->Triangulate(set, &points);
      const Camera& cam = rig->rig().cameras[c];
      const double height = HeightPx(cam, f.keypoints_m);
      for (size_t i = 0; i < limbs.size(); ++i) {
        const int k = limbs[i];
        const Keypoint2D& kp = f.views[c].person(0)[k];
        if (!kp.detected() || !points.keypoints[k].valid()) continue;
        const Eigen::Vector2d r =
            Eigen::Vector2d(kp.x, kp.y) - ProjectPoint(cam, points.keypoints[k].position_m);
        out.residual_frac.push_back(r.norm() / height);
        out.per_keypoint[k].push_back(r.norm() / height);
        // Gross errors (> 10 % of the height) are counted apart, as on the take: the
        // autocorrelation describes the detector's usual error.
        if (r.norm() > 0.1 * height) continue;
        out.series[(c * limbs.size() + i) * 2][t] = r.x();
        out.series[(c * limbs.size() + i) * 2 + 1][t] = r.y();
      }
    }
  }
  return out;
}

TEST(SyntheticRig, RealisticDetectorMeasuresLikeTheRealTake) {
  // The real take (docs/mocapd.md): 4 cameras at 60 fps; leave-one-view-out residuals of the
  // 12 limb keypoints: median 2.9 % of the person's height, lag-1 autocorrelation about 0.85,
  // hips 3.7-4.0 % against wrists 2.0-2.7 %. Each must land within 25 %.
  SyntheticRigConfig config;
  config.ring.num_cameras = 4;
  config.noise = SynthNoiseConfig::Realistic();
  SyntheticRig rig(WalkAt(60.0), std::nullopt, config);
  const LeaveOneOut m = MeasureLeaveOneOut(&rig, 3 * rig.clip_frames());
  const double median_pct = 100 * Median(m.residual_frac);
  EXPECT_GT(median_pct, 0.75 * 2.9);
  EXPECT_LT(median_pct, 1.25 * 2.9);

  std::vector<double> lag1;
  for (const std::vector<double>& s : m.series) {
    const double r = Autocorrelation(s, 1);
    if (std::isfinite(r)) lag1.push_back(r);
  }
  ASSERT_GT(lag1.size(), 80u);
  EXPECT_GT(Median(lag1), 0.75 * 0.85);
  EXPECT_LT(Median(lag1), 1.25 * 0.85);

  const KeypointLayout& l = rig.layout();
  auto median_of = [&](const char* a, const char* b) {
    return 0.5 * (Median(m.per_keypoint.at(Find(l, a))) + Median(m.per_keypoint.at(Find(l, b))));
  };
  const double ratio = median_of("left_hip", "right_hip") / median_of("left_wrist", "right_wrist");
  const double real_ratio = 3.85 / 2.35;
  EXPECT_GT(ratio, 0.75 * real_ratio);
  EXPECT_LT(ratio, 1.25 * real_ratio);
  std::printf("leave-one-view-out: median %.2f %% of height, lag-1 %.3f, hip/wrist %.2f\n",
              median_pct, Median(lag1), ratio);
}

// Per (view, keypoint, axis): the detection minus the exact projection, over `frames` frames.
std::vector<std::vector<double>> InjectedErrors(SyntheticRig* rig, int frames,
                                                std::vector<double>* per_height = nullptr) {
  const int C = rig->rig().size(), K = rig->layout().size();
  std::vector<std::vector<double>> series(static_cast<size_t>(C) * K * 2,
                                          std::vector<double>(frames, NAN));
  SynthFrame f;
  for (int t = 0; t < frames; ++t) {
    EXPECT_TRUE(rig->Next(&f));
    for (int c = 0; c < C; ++c) {
      const Camera& cam = rig->rig().cameras[c];
      const double height = HeightPx(cam, f.keypoints_m);
      for (int k = 0; k < K; ++k) {
        const Keypoint2D& kp = f.views[c].person(0)[k];
        if (!kp.detected()) continue;
        const Eigen::Vector2d e = Eigen::Vector2d(kp.x, kp.y) - ProjectPoint(cam, f.keypoints_m[k]);
        series[(c * K + k) * 2][t] = e.x();
        series[(c * K + k) * 2 + 1][t] = e.y();
        if (per_height) per_height->push_back(e.norm() / height);
      }
    }
  }
  return series;
}

// The drift only: no offsets, gross errors, occlusion, dropouts or swaps.
SynthNoiseConfig DriftOnly() {
  SynthNoiseConfig n = SynthNoiseConfig::Realistic();
  n.offset_front_frac = n.offset_back_frac = 0;
  n.gross_rate = 0;
  n.occluded_error_factor = 1;
  n.occluded_drop_prob = 0;
  n.dropout_prob = n.swap_prob = n.frame_drop_prob = 0;
  return n;
}

TEST(SyntheticRig, RealisticDriftIsTheSameInSecondsAtAnyRate) {
  // Correlation over 1/30 s: lag 1 at 30 fps, 2 at 60, 4 at 120.
  std::vector<double> at;
  for (const auto& [fps, lag] : {std::pair{30.0, 1}, {60.0, 2}, {120.0, 4}}) {
    SyntheticRigConfig config;
    config.noise = DriftOnly();
    SyntheticRig rig(WalkAt(fps), std::nullopt, config);
    std::vector<double> r;
    for (const std::vector<double>& s : InjectedErrors(&rig, 2 * rig.clip_frames())) {
      const double a = Autocorrelation(s, lag);
      if (std::isfinite(a)) r.push_back(a);
    }
    at.push_back(Median(r));
  }
  // rho = exp(-dt / drift_time_s) of the drift, drift_share of the variance.
  const SynthNoiseConfig n = DriftOnly();
  EXPECT_NEAR(at[0], n.drift_share * std::exp(-1.0 / 30 / n.drift_time_s), 0.05);
  EXPECT_NEAR(at[1], at[0], 0.05);
  EXPECT_NEAR(at[2], at[0], 0.05);
  // At 30 fps lag 1 is the same time as lag 4 at 120 fps; lag 1 at 120 fps is far smoother.
  SyntheticRigConfig config;
  config.noise = DriftOnly();
  config.noise.drift_share = 1.0;
  SyntheticRig rig(WalkAt(120.0), std::nullopt, config);
  std::vector<double> r;
  for (const std::vector<double>& s : InjectedErrors(&rig, 2 * rig.clip_frames()))
    if (std::isfinite(Autocorrelation(s, 1))) r.push_back(Autocorrelation(s, 1));
  EXPECT_NEAR(Median(r), std::exp(-1.0 / 120 / n.drift_time_s), 0.01);
  EXPECT_GT(Median(r), at[0] + 0.05);
}

TEST(SyntheticRig, RealisticErrorIsAShareOfTheImageHeight) {
  // A ring twice as far: the person half as tall in the image, the error in pixels halved,
  // the same share of the height.
  std::vector<double> px_median, share_median;
  for (double radius : {4.0, 8.0}) {
    SyntheticRigConfig config;
    config.ring.radius_m = radius;
    config.noise = DriftOnly();
    SyntheticRig rig(WalkAt(30.0), std::nullopt, config);
    std::vector<double> share;
    std::vector<double> px;
    for (const std::vector<double>& s : InjectedErrors(&rig, rig.clip_frames(), &share))
      for (double v : s)
        if (std::isfinite(v)) px.push_back(std::abs(v));
    px_median.push_back(Median(px));
    share_median.push_back(Median(share));
  }
  EXPECT_NEAR(px_median[1] / px_median[0], 0.5, 0.08);
  EXPECT_NEAR(share_median[1], share_median[0], 0.1 * share_median[0]);
  // noise_scale multiplies it.
  SyntheticRigConfig config;
  config.noise = DriftOnly();
  config.noise.noise_scale = 2.0;
  SyntheticRig rig(WalkAt(30.0), std::nullopt, config);
  std::vector<double> share;
  InjectedErrors(&rig, rig.clip_frames(), &share);
  EXPECT_NEAR(Median(share), 2 * share_median[0], 0.1 * share_median[0]);
}

// Facing direction of the subject (Y up): (left - right) x up, horizontal.
double CosView(const KeypointLayout& l, const std::vector<Eigen::Vector3d>& p,
               const Eigen::Vector3d& camera) {
  const Eigen::Vector3d across = p[Find(l, "left_hip")] - p[Find(l, "right_hip")] +
                                 p[Find(l, "left_shoulder")] - p[Find(l, "right_shoulder")];
  Eigen::Vector3d forward = across.cross(Eigen::Vector3d::UnitY());
  forward.y() = 0;
  Eigen::Vector3d to_camera = camera - 0.5 * (p[Find(l, "left_hip")] + p[Find(l, "right_hip")]);
  to_camera.y() = 0;
  return forward.normalized().dot(to_camera.normalized());
}

TEST(SyntheticRig, RealisticOffsetPerCameraIsLargerFromBehind) {
  // Offsets alone: every keypoint of a view shifted alike, by more when the camera sees the
  // subject's back.
  SyntheticRigConfig config;
  config.noise = DriftOnly();
  config.noise.error_height_frac = 1e-9;
  config.noise.offset_front_frac = 0.01;
  config.noise.offset_back_frac = 0.04;
  config.noise.occluded_error_factor = 1;
  SyntheticRig rig(WalkAt(30.0), std::nullopt, config);
  SynthFrame f;
  double front = 0, back = 0;
  int n_front = 0, n_back = 0;
  for (int t = 0; t < rig.clip_frames(); ++t) {
    ASSERT_TRUE(rig.Next(&f));
    for (int c = 0; c < rig.rig().size(); ++c) {
      const Camera& cam = rig.rig().cameras[c];
      const double height = HeightPx(cam, f.keypoints_m);
      std::vector<Eigen::Vector2d> shifts;
      for (int k = 0; k < rig.layout().size(); ++k) {
        const Keypoint2D& kp = f.views[c].person(0)[k];
        if (kp.detected())
          shifts.push_back(Eigen::Vector2d(kp.x, kp.y) - ProjectPoint(cam, f.keypoints_m[k]));
      }
      ASSERT_FALSE(shifts.empty());
      for (const Eigen::Vector2d& s : shifts) EXPECT_LT((s - shifts[0]).norm(), 1e-3);
      const double share = shifts[0].norm() / height;
      EXPECT_GE(share, 0.01 - 1e-3);
      EXPECT_LE(share, 0.04 + 1e-3);
      const double cos_view = CosView(rig.layout(), f.keypoints_m, cam.Centre());
      if (cos_view > 0.5) front += share, ++n_front;
      if (cos_view < -0.5) back += share, ++n_back;
    }
  }
  ASSERT_GT(n_front, 0);
  ASSERT_GT(n_back, 0);
  EXPECT_GT(back / n_back, 2.0 * front / n_front);
}

TEST(SyntheticRig, RealisticGrossErrorsAreRareAndLastAFewFrames) {
  SyntheticRigConfig config;
  config.noise = DriftOnly();
  config.noise.gross_rate = 0.01;
  config.noise.gross_max_frames = 4;
  SyntheticRig rig(WalkAt(30.0), std::nullopt, config);
  std::vector<double> share;
  const std::vector<std::vector<double>> series = InjectedErrors(&rig, 3 * rig.clip_frames(), &share);
  const double gross = std::count_if(share.begin(), share.end(), [](double s) { return s > 0.1; });
  // 1 % starts per view and frame, 2.5 frames each: about 2.5 % of keypoint views (the
  // drift alone passes 10 % of the height almost never).
  EXPECT_NEAR(gross / share.size(), 0.025, 0.008);
  // The default is as rare as measured on the take: 0.2 % of keypoint views.
  SyntheticRigConfig real;
  real.noise = SynthNoiseConfig::Realistic();
  real.noise.occluded_error_factor = 1;
  SyntheticRig take(WalkAt(30.0), std::nullopt, real);
  share.clear();
  InjectedErrors(&take, 3 * take.clip_frames(), &share);
  const double rare = std::count_if(share.begin(), share.end(), [](double s) { return s > 0.1; });
  EXPECT_GT(rare / share.size(), 0.0005);
  EXPECT_LT(rare / share.size(), 0.006);
}

TEST(SyntheticRig, RealisticConfidenceBarelyPredictsTheError) {
  // On the take: 21.8 px in the lowest confidence quartile, 20.1 px in the highest.
  SyntheticRigConfig config;
  config.noise = SynthNoiseConfig::Realistic();
  SyntheticRig rig(WalkAt(30.0), std::nullopt, config);
  SynthFrame f;
  std::vector<std::pair<float, double>> confidence_error;
  for (int t = 0; t < 2 * rig.clip_frames(); ++t) {
    ASSERT_TRUE(rig.Next(&f));
    for (int c = 0; c < rig.rig().size(); ++c) {
      const Camera& cam = rig.rig().cameras[c];
      for (int k = 0; k < rig.layout().size(); ++k) {
        const Keypoint2D& kp = f.views[c].person(0)[k];
        if (!kp.detected()) continue;
        const double e = (Eigen::Vector2d(kp.x, kp.y) - ProjectPoint(cam, f.keypoints_m[k])).norm();
        confidence_error.emplace_back(kp.confidence, e);
      }
    }
  }
  std::sort(confidence_error.begin(), confidence_error.end());
  const size_t q = confidence_error.size() / 4;
  std::vector<double> low, high, confidences;
  for (size_t i = 0; i < q; ++i) low.push_back(confidence_error[i].second);
  for (size_t i = confidence_error.size() - q; i < confidence_error.size(); ++i)
    high.push_back(confidence_error[i].second);
  const double ratio = Median(low) / Median(high);
  EXPECT_GT(ratio, 1.0);  // weakly tied, still tied
  EXPECT_LT(ratio, 1.3);  // not the white rig's oracle (the take: 1.08)
  std::printf("confidence quartiles: median error %.2f px lowest, %.2f px highest\n", Median(low),
              Median(high));
  // And it does not sink below the triangulation's min_confidence (0.3).
  const double below = std::count_if(confidence_error.begin(), confidence_error.end(),
                                     [](const auto& p) { return p.first < 0.3f; });
  EXPECT_LT(below / confidence_error.size(), 0.05);
}

TEST(SyntheticRig, RealisticSelfOcclusionHidesKeypointsBehindTheBody) {
  SyntheticRigConfig config;
  config.noise = SynthNoiseConfig::Realistic();
  config.noise.dropout_prob = 0;
  config.noise.swap_prob = 0;
  config.noise.occluded_drop_prob = 0.5;
  SyntheticRig rig(WalkAt(30.0), std::nullopt, config);
  const KeypointLayout& l = rig.layout();
  const int K = l.size();
  SynthFrame f;
  int occluded = 0, dropped = 0, behind = 0, views = 0;
  for (int t = 0; t < rig.clip_frames(); ++t) {
    ASSERT_TRUE(rig.Next(&f));
    for (int c = 0; c < rig.rig().size(); ++c) {
      const Camera& cam = rig.rig().cameras[c];
      const Eigen::Vector3d torso =
          0.25 * (f.keypoints_m[Find(l, "left_hip")] + f.keypoints_m[Find(l, "right_hip")] +
                  f.keypoints_m[Find(l, "left_shoulder")] + f.keypoints_m[Find(l, "right_shoulder")]);
      const double torso_depth = (cam.Rotation() * torso + cam.translation_m).z();
      for (int k = 0; k < K; ++k) {
        const uint8_t flags = f.corruption[c * K + k];
        if (flags & kSynthOutOfImage) continue;
        ++views;
        if (!(flags & kSynthOccluded)) continue;
        ++occluded;
        dropped += !f.views[c].person(0)[k].detected();
        behind += (cam.Rotation() * f.keypoints_m[k] + cam.translation_m).z() > torso_depth;
      }
    }
  }
  // Some keypoints are hidden from some cameras, half of those dropped, and they lie behind
  // the body from that camera.
  EXPECT_GT(occluded, views / 50);
  EXPECT_LT(occluded, views / 3);
  EXPECT_NEAR(static_cast<double>(dropped) / occluded, 0.5, 0.1);
  EXPECT_GT(static_cast<double>(behind) / occluded, 0.8);
}

TEST(SyntheticRig, RealisticSameSeedSameFramesOtherSeedOtherFrames) {
  SyntheticRigConfig config;
  config.noise = SynthNoiseConfig::Realistic();
  SyntheticRig a = MakeRig(config), b = MakeRig(config);
  config.seed = 2;
  SyntheticRig other = MakeRig(config);
  SynthFrame fa, fb, fo;
  int differ = 0;
  for (int i = 0; i < 40; ++i) {
    ASSERT_TRUE(a.Next(&fa));
    ASSERT_TRUE(b.Next(&fb));
    ASSERT_TRUE(other.Next(&fo));
    for (int c = 0; c < a.rig().size(); ++c) {
      for (int k = 0; k < a.layout().size(); ++k) {
        EXPECT_EQ(fa.views[c].person(0)[k].x, fb.views[c].person(0)[k].x);
        EXPECT_EQ(fa.views[c].person(0)[k].confidence, fb.views[c].person(0)[k].confidence);
        differ += fa.views[c].person(0)[k].x != fo.views[c].person(0)[k].x;
      }
    }
  }
  EXPECT_GT(differ, 40 * 8 * 20);
}

TEST(SyntheticRig, RealisticParametersOutOfRangeAreRefusedByName) {
  auto message = [](const std::function<void(SynthNoiseConfig*)>& change) {
    SynthNoiseConfig n = SynthNoiseConfig::Realistic();
    change(&n);
    try {
      n.Check();
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_NE(message([](SynthNoiseConfig* n) { n->noise_scale = 0; }).find("noise_scale"),
            std::string::npos);
  EXPECT_NE(message([](SynthNoiseConfig* n) { n->drift_time_s = 0; }).find("drift_time_s"),
            std::string::npos);
  EXPECT_NE(message([](SynthNoiseConfig* n) { n->drift_share = 1.5; }).find("drift_share"),
            std::string::npos);
  EXPECT_NE(message([](SynthNoiseConfig* n) { n->error_height_frac = -0.01; })
                .find("error_height_frac"),
            std::string::npos);
  EXPECT_NE(message([](SynthNoiseConfig* n) { n->keypoint_factors.hip = -1; })
                .find("keypoint_factors.hip"),
            std::string::npos);
  EXPECT_NE(message([](SynthNoiseConfig* n) { n->gross_max_frac = 0.01; }).find("gross_max_frac"),
            std::string::npos);
  EXPECT_NE(message([](SynthNoiseConfig* n) { n->offset_back_frac = NAN; })
                .find("offset_back_frac"),
            std::string::npos);
  EXPECT_EQ(message([](SynthNoiseConfig*) {}), "");
}

TEST(SyntheticRig, RejectsBadConfigurations) {
  SyntheticRigConfig config;
  config.noise.dropout_prob = 1.5;
  EXPECT_THROW(MakeRig(config), InputError);
  config = SyntheticRigConfig{};
  config.ring.num_cameras = 1;
  EXPECT_THROW(MakeRig(config), InputError);
}


// --- Several performers ----------------------------------------------------------------

SynthMotion Shipped(const std::string& clip) {
  return LoadSynthMotion(test::ShippedDataPath("clips/" + clip),
                         test::ShippedDataPath("keypoint_maps/bandai_namco_halpe26.yaml"));
}

// n performers: the bundled walk and wave, alternating.
std::vector<SynthMotion> WalkAndWave(int n) {
  std::vector<SynthMotion> out;
  for (int i = 0; i < n; ++i) out.push_back(Shipped(i % 2 ? "wave_both_hands.bvh" : "walk_normal.bvh"));
  return out;
}

// Horizontal root (Hips) position of performer p in a frame, through FK of its channels.
Eigen::Vector3d RootOf(const SyntheticRig& rig, const SynthFrame& f, int p) {
  const Skeleton& s = rig.performer_skeleton(p);
  WorldPose world;
  ForwardKinematics(s, f.people[p].channels.data(), &world);
  Eigen::Vector3d r = world.position[s.Find("Hips")] * rig.performer(p).map.skeleton_unit_m;
  r.y() = 0.0;
  return r;
}

TEST(SyntheticRigPeople, EveryPerformerIsInEveryViewWithItsTruth) {
  SyntheticRigConfig config;
  config.noise = SynthNoiseConfig::None();
  SyntheticRig rig(WalkAndWave(3), std::nullopt, config);
  ASSERT_EQ(rig.num_performers(), 3);
  const int K = rig.layout().size();
  SynthFrame f;
  WorldPose world;
  std::vector<Eigen::Vector3d> keypoints;
  for (int t = 0; t < 60; ++t) {
    ASSERT_TRUE(rig.Next(&f));
    ASSERT_EQ(f.people.size(), 3u);
    // Performer 0 is the subject of the single-person fields.
    EXPECT_EQ(f.people[0].channels, f.channels);
    for (int p = 0; p < 3; ++p) {
      // The truth is self-consistent: FK of the channels gives the keypoints.
      ForwardKinematics(rig.performer_skeleton(p), f.people[p].channels.data(), &world);
      KeypointsFromPose(rig.performer(p).map, world, &keypoints);
      for (int k = 0; k < K; ++k)
        EXPECT_LT((keypoints[k] - f.people[p].keypoints_m[k]).norm(), 1e-9) << p << " " << k;
    }
    std::vector<int> seen(3, 0);
    for (int c = 0; c < rig.rig().size(); ++c) {
      const CameraFrame2D& v = f.views[c];
      ASSERT_EQ(static_cast<int>(f.detection_person[c].size()), v.num_people);
      std::vector<int> who = f.detection_person[c];
      std::sort(who.begin(), who.end());
      EXPECT_EQ(who, (std::vector<int>{0, 1, 2})) << "camera " << c;
      for (int d = 0; d < v.num_people; ++d) {
        EXPECT_EQ(v.track_ids[d], 0);
        const int p = f.detection_person[c][d];
        int detected = 0;
        for (int k = 0; k < K; ++k) {
          const Keypoint2D& kp = v.person(d)[k];
          if (!kp.detected()) continue;
          ++detected;
          const Eigen::Vector2d truth = ProjectPoint(rig.rig().cameras[c], f.people[p].keypoints_m[k]);
          EXPECT_LT((Eigen::Vector2d(kp.x, kp.y) - truth).norm(), 1e-3);
        }
        seen[p] += detected >= kSynthSeenKeypoints;
      }
    }
    for (int p = 0; p < 3; ++p) EXPECT_EQ(f.people[p].views_seen, seen[p]);
  }
}

TEST(SyntheticRigPeople, DetectionsAreShuffledPerViewAndFrame) {
  SyntheticRigConfig config;
  config.noise = SynthNoiseConfig::None();
  SyntheticRig shuffled(WalkAndWave(3), std::nullopt, config);
  config.people.shuffle = false;
  SyntheticRig ordered(WalkAndWave(3), std::nullopt, config);
  SynthFrame f;
  std::map<std::vector<int>, int> orders;
  for (int t = 0; t < 50; ++t) {
    ASSERT_TRUE(shuffled.Next(&f));
    for (const std::vector<int>& who : f.detection_person) ++orders[who];
    ASSERT_TRUE(ordered.Next(&f));
    for (const std::vector<int>& who : f.detection_person) EXPECT_EQ(who, (std::vector<int>{0, 1, 2}));
  }
  EXPECT_EQ(orders.size(), 6u);  // every order of three
  for (const auto& [order, n] : orders) EXPECT_GT(n, 400 / 6 / 2);
}

TEST(SyntheticRigPeople, PerformersKeepTheirSeparationAndSomePathsCross) {
  SyntheticRigConfig config;
  config.noise = SynthNoiseConfig::None();
  config.people.min_separation_m = 0.8;
  SyntheticRig rig(WalkAndWave(4), std::nullopt, config);
  // The second walker (performer 2) is turned across the first.
  EXPECT_NEAR(std::abs(rig.performer_yaw_deg(2)), 90.0, 1e-6);
  EXPECT_EQ(rig.performer_yaw_deg(1), 0.0);
  // Distinct places, neighbours spacing_m apart.
  for (int i = 0; i < 4; ++i) {
    EXPECT_NEAR((rig.performer_place_m(i) - rig.performer_place_m((i + 1) % 4)).norm(), 1.6, 1e-9);
  }
  // The ring fits the walks (each 8 m long).
  EXPECT_GT(rig.radius_m(), 1.13 + 4.0 + 3.0 - 0.2);
  std::vector<std::vector<Eigen::Vector3d>> roots(4);
  SynthFrame f;
  double closest = 1e9;
  for (int t = 0; t < 3 * rig.clip_frames(); ++t) {
    ASSERT_TRUE(rig.Next(&f));
    for (int p = 0; p < 4; ++p) roots[p].push_back(RootOf(rig, f, p));
    for (int a = 0; a < 4; ++a)
      for (int b = a + 1; b < 4; ++b) closest = std::min(closest, (roots[a].back() - roots[b].back()).norm());
  }
  EXPECT_GE(closest, 0.8);
  // The walkers' paths cross: each goes where the other has been.
  double crossing = 1e9;
  for (const Eigen::Vector3d& a : roots[0])
    for (const Eigen::Vector3d& b : roots[2]) crossing = std::min(crossing, (a - b).norm());
  EXPECT_LT(crossing, 0.1);
  // Without crossing nobody is turned.
  config.people.crossing = false;
  SyntheticRig parallel(WalkAndWave(4), std::nullopt, config);
  for (int i = 0; i < 4; ++i) EXPECT_EQ(parallel.performer_yaw_deg(i), 0.0);
}

TEST(SyntheticRigPeople, ASeparationNoPlacementAllowsIsRefusedByName) {
  SyntheticRigConfig config;
  config.people.spacing_m = 0.5;
  config.people.min_separation_m = 3.0;  // the walks are 8 m long
  try {
    SyntheticRig rig(WalkAndWave(4), std::nullopt, config);
    FAIL() << "accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("min_separation_m"), std::string::npos) << e.what();
  }
}

TEST(SyntheticRigPeople, GhostsAreRareOneViewDetectionsOfNobody) {
  SyntheticRigConfig config;
  config.noise = SynthNoiseConfig::None();
  config.people.ghost_rate = 0.05;
  SyntheticRig rig(WalkAndWave(2), std::nullopt, config);
  const int K = rig.layout().size();
  const int C = rig.rig().size();
  TriangulatorConfig tc;
  tc.min_confidence = 0.0;
  tc.max_reprojection_error_px = 1e9;
  Triangulator triangulator(rig.rig(), rig.layout(), tc);
  SynthFrame f;
  KeypointFrame3D points;
  int64_t views = 0, ghosts = 0, pairs = 0, inconsistent = 0;
  for (int t = 0; t < 3000; ++t) {
    ASSERT_TRUE(rig.Next(&f));
    FrameSet set;
    set.views = f.views;
    set.present.assign(C, 0);
    for (int c = 0; c < C; ++c) {
      ++views;
      int here = 0;
      for (int d = 0; d < f.views[c].num_people; ++d) {
        if (f.detection_person[c][d] >= 0) continue;
        ++here;
        for (int k = 0; k < K; ++k) {
          const Keypoint2D& kp = f.views[c].person(d)[k];
          if (kp.detected()) {
            EXPECT_LE(kp.confidence, 0.56f);
          }
        }
        // That view's ghost alone, for the cross-view check.
        CameraFrame2D& v = set.views[c];
        std::copy(f.views[c].person(d).begin(), f.views[c].person(d).end(), v.keypoints.begin());
        v.Resize(&rig.layout(), 1);
        set.present[c] = 1;
        ++set.num_present;
      }
      EXPECT_LE(here, 1);
      ghosts += here;
    }
    if (set.num_present < 2) continue;
    // Ghosts of several views are no one person: they do not triangulate.
    triangulator.Triangulate(set, &points);
    std::vector<double> errors;
    for (const Keypoint3D& k : points.keypoints)
      if (k.valid()) errors.push_back(k.reprojection_error_px);
    if (errors.empty()) continue;
    ++pairs;
    inconsistent += Median(errors) > 10.0;
  }
  EXPECT_NEAR(static_cast<double>(ghosts) / views, 0.05, 0.006);
  ASSERT_GT(pairs, 50);
  EXPECT_GT(inconsistent, 0.95 * pairs);
}

TEST(SyntheticRigPeople, APersonBehindAnotherIsHidden) {
  // Two performers waving in place 1 m apart on the line of cameras 1 and 5: from camera 1
  // performer 1 stands behind performer 0, from camera 5 the other way round.
  auto build = [](bool occlusion) {
    SyntheticRigConfig config;
    config.noise = SynthNoiseConfig::Realistic();
    config.noise.dropout_prob = 0.0;
    config.noise.swap_prob = 0.0;
    config.noise.occluded_drop_prob = 1.0;
    config.people.spacing_m = 1.0;
    config.people.occlusion = occlusion;
    config.people.shuffle = false;
    std::vector<SynthMotion> m;
    m.push_back(Shipped("wave_both_hands.bvh"));
    m.push_back(Shipped("wave_both_hands.bvh"));
    return SyntheticRig(std::move(m), std::nullopt, config);
  };
  SyntheticRig hidden = build(true), visible = build(false);
  ASSERT_NEAR(hidden.performer_place_m(0).z(), 0.0, 1e-9);
  ASSERT_GT(hidden.performer_place_m(0).x(), 0.4);
  const int K = hidden.layout().size();
  SynthFrame fh, fv;
  // Per camera: performer 0's occluded flags, performer 1's detected keypoints.
  std::vector<int> occluded_h(8, 0), occluded_v(8, 0), detected_h(8, 0), detected_v(8, 0);
  for (int t = 0; t < 100; ++t) {
    ASSERT_TRUE(hidden.Next(&fh));
    ASSERT_TRUE(visible.Next(&fv));
    for (int c : {0, 4}) {
      for (int k = 0; k < K; ++k) {
        occluded_h[c] += (fh.corruption[c * K + k] & kSynthOccluded) != 0;
        occluded_v[c] += (fv.corruption[c * K + k] & kSynthOccluded) != 0;
      }
      for (int d = 0; d < fh.views[c].num_people; ++d) {
        if (fh.detection_person[c][d] != 1) continue;
        for (const Keypoint2D& kp : fh.views[c].person(d)) detected_h[c] += kp.detected();
      }
      for (int d = 0; d < fv.views[c].num_people; ++d) {
        if (fv.detection_person[c][d] != 1) continue;
        for (const Keypoint2D& kp : fv.views[c].person(d)) detected_v[c] += kp.detected();
      }
    }
  }
  // Camera 5 sees performer 0 behind performer 1: many more of its keypoints hidden.
  EXPECT_GT(occluded_h[4], occluded_v[4] + 100 * 5);
  // Camera 1 sees performer 0 in front: the same as without others.
  EXPECT_EQ(occluded_h[0], occluded_v[0]);
  // And performer 1 behind performer 0 from camera 1 loses keypoints (dropped: drop prob 1).
  EXPECT_LT(detected_h[0], detected_v[0] - 100 * 5);
  EXPECT_EQ(detected_h[4], detected_v[4]);
}

TEST(SyntheticRigPeople, BodyScaleMakesASmallerPersonWithTheSameMotion) {
  SyntheticRigConfig config;
  config.noise = SynthNoiseConfig::None();
  config.people.body_scales = {1.0, 0.8};
  std::vector<SynthMotion> m;
  m.push_back(Shipped("wave_both_hands.bvh"));
  m.push_back(Shipped("wave_both_hands.bvh"));
  m.push_back(Shipped("wave_both_hands.bvh"));  // scales cycle: 1.0 again
  SyntheticRig rig(std::move(m), std::nullopt, config);
  EXPECT_EQ(rig.body_scale(1), 0.8);
  EXPECT_EQ(rig.body_scale(2), 1.0);
  const Skeleton& big = rig.performer_skeleton(0);
  const Skeleton& small = rig.performer_skeleton(1);
  for (int j = 1; j < big.num_joints(); ++j)
    EXPECT_NEAR((small.offset(j) - 0.8 * big.offset(j)).norm(), 0.0, 1e-9) << big.name(j);
  const KeypointLayout& l = rig.layout();
  const int shoulder = l.Find("left_shoulder"), elbow = l.Find("left_elbow"),
            ankle = l.Find("left_ankle"), head = l.Find("head");
  SynthFrame f;
  double head_a = 0.0, head_b = 0.0;
  for (int t = 0; t < rig.clip_frames(); ++t) {  // every clip frame once for each
    ASSERT_TRUE(rig.Next(&f));
    const auto& a = f.people[0].keypoints_m;
    const auto& b = f.people[1].keypoints_m;
    EXPECT_NEAR((b[shoulder] - b[elbow]).norm(), 0.8 * (a[shoulder] - a[elbow]).norm(), 1e-9);
    EXPECT_GT(a[head].y() - a[ankle].y(), b[head].y() - b[ankle].y());
    head_a += a[head].y();
    head_b += b[head].y();
  }
  // Scaled about the floor: the head 0.8 times as high above the ground.
  EXPECT_NEAR(head_b, 0.8 * head_a, 1e-6);
}

TEST(SyntheticRigPeople, OnePerformerIsTheSingleSubjectRig) {
  // Settings of the people stay out of a one-performer rig without ghosts: its frames are the
  // single-subject rig's, whatever they say.
  SyntheticRigConfig config;
  config.seed = 8;
  config.noise = SynthNoiseConfig::Realistic();
  config.noise.spike_rate = 0.1;
  config.noise.distractor_visible = true;
  SyntheticRig single = MakeRig(config);
  config.people.shuffle = false;
  config.people.occlusion = false;
  config.people.crossing = false;
  config.people.spacing_m = 3.0;
  std::vector<SynthMotion> one;
  one.push_back(Motion("walk_turn_left_90f.bvh"));
  SyntheticRig listed(std::move(one), Motion("bow_active_30f.bvh"), config);
  SynthFrame a, b;
  for (int i = 0; i < 60; ++i) {
    ASSERT_TRUE(single.Next(&a));
    ASSERT_TRUE(listed.Next(&b));
    ExpectSameFrame(a, b);
    for (const CameraFrame2D& v : a.views) EXPECT_EQ(v.track_ids, (std::vector<int32_t>{1, 2}));
    ASSERT_EQ(a.people.size(), 1u);
    EXPECT_EQ(a.people[0].keypoints_m, a.keypoints_m);
    EXPECT_EQ(a.detection_person[0], (std::vector<int>{0, -1}));
  }
}

TEST(SyntheticRigPeople, AddingPerformersLeavesTheSubjectsDrawsAlone) {
  SyntheticRigConfig config;
  config.seed = 31;
  config.noise = SynthNoiseConfig::None();
  config.noise.dropout_prob = 0.1;
  config.noise.swap_prob = 0.05;
  config.noise.frame_drop_prob = 0.1;
  std::vector<SynthMotion> one;
  one.push_back(Shipped("walk_normal.bvh"));
  SyntheticRig alone(std::move(one), std::nullopt, config);
  SyntheticRig among(WalkAndWave(3), std::nullopt, config);
  const int K = alone.layout().size();
  SynthFrame fa, fb;
  int dropouts = 0;
  for (int t = 0; t < 60; ++t) {
    ASSERT_TRUE(alone.Next(&fa));
    ASSERT_TRUE(among.Next(&fb));
    EXPECT_EQ(fa.delivered, fb.delivered);
    for (int c = 0; c < 8; ++c) {
      EXPECT_EQ(fa.views[c].arrival_time_ns, fb.views[c].arrival_time_ns);
      for (int k = 0; k < K; ++k) {
        const uint8_t a = fa.corruption[c * K + k], b = fb.corruption[c * K + k];
        EXPECT_EQ(a & kSynthSwapped, b & kSynthSwapped);
        if (!((a | b) & kSynthOutOfImage)) {
          EXPECT_EQ(a & kSynthDropout, b & kSynthDropout);
        }
        dropouts += (a & kSynthDropout) != 0;
      }
    }
  }
  EXPECT_GT(dropouts, 100);
}

TEST(SyntheticRigPeople, SpikesTakeALimbFromTheNearestPerformerWithoutADistractor) {
  SyntheticRigConfig config;
  config.noise = SynthNoiseConfig::None();
  config.noise.spike_rate = 0.1;
  SyntheticRig rig(WalkAndWave(2), std::nullopt, config);
  const int K = rig.layout().size();
  SynthFrame f;
  int spiked = 0, from_other = 0;
  for (int t = 0; t < 300; ++t) {
    ASSERT_TRUE(rig.Next(&f));
    for (int c = 0; c < 8; ++c) {
      for (int d = 0; d < f.views[c].num_people; ++d) {
        if (f.detection_person[c][d] != 0) continue;
        for (int k = 0; k < K; ++k) {
          const Keypoint2D& kp = f.views[c].person(d)[k];
          if (!(f.corruption[c * K + k] & kSynthSpike) || !kp.detected()) continue;
          ++spiked;
          const Eigen::Vector2d other = ProjectPoint(rig.rig().cameras[c], f.people[1].keypoints_m[k]);
          from_other += (Eigen::Vector2d(kp.x, kp.y) - other).norm() < 1e-3;
        }
      }
    }
  }
  ASSERT_GT(spiked, 100);
  EXPECT_EQ(from_other, spiked);
}

TEST(SyntheticRigPeople, SameSeedSameFrames) {
  SyntheticRigConfig config;
  config.noise = SynthNoiseConfig::Realistic();
  config.people.ghost_rate = 0.05;
  SyntheticRig a(WalkAndWave(3), std::nullopt, config), b(WalkAndWave(3), std::nullopt, config);
  SynthFrame fa, fb;
  for (int t = 0; t < 40; ++t) {
    ASSERT_TRUE(a.Next(&fa));
    ASSERT_TRUE(b.Next(&fb));
    ExpectSameFrame(fa, fb);
    EXPECT_EQ(fa.detection_person, fb.detection_person);
  }
}

TEST(SyntheticRigPeople, BadPeopleSettingsAreRefusedByName) {
  auto message = [](const std::function<void(SynthPeopleConfig*)>& change) {
    SynthPeopleConfig p;
    change(&p);
    try {
      p.Check();
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  auto names = [&](const std::function<void(SynthPeopleConfig*)>& change, const char* field) {
    const std::string m = message(change);
    EXPECT_NE(m.find(field), std::string::npos) << "'" << m << "' lacks " << field;
  };
  names([](SynthPeopleConfig* p) { p->body_scales = {1.0, 0.1}; }, "people.body_scales[1]");
  names([](SynthPeopleConfig* p) { p->body_scales = {NAN}; }, "people.body_scales[0]");
  names([](SynthPeopleConfig* p) { p->spacing_m = 0; }, "people.spacing_m");
  names([](SynthPeopleConfig* p) { p->min_separation_m = -1; }, "people.min_separation_m");
  names([](SynthPeopleConfig* p) { p->ghost_rate = 1.5; }, "people.ghost_rate");
  EXPECT_EQ(message([](SynthPeopleConfig*) {}), "");
  // The rig checks them.
  SyntheticRigConfig config;
  config.people.ghost_rate = -0.1;
  EXPECT_THROW(MakeRig(config), InputError);
}

}  // namespace
}  // namespace mocap
