// The whole camera pipeline against the synthetic rig's ground truth, on the committed clips.
#include "service/eval/pipeline_evaluation.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "ik/bvh.h"
#include "ik/fk.h"
#include "ik/rotation.h"

#include "ik/input_error.h"
#include "tests/ik/test_paths.h"

namespace mocap {
namespace {

std::vector<std::string> Clips() {
  return {test::DataPath("bvh/bow_active_30f.bvh"), test::DataPath("bvh/walk_turn_left_90f.bvh")};
}

PipelineEvalConfig BaseConfig() {
  PipelineEvalConfig c;
  c.keypoint_map_path = test::ShippedDataPath("keypoint_maps/bandai_namco_halpe26.yaml");
  c.rest_pose_path = test::ShippedDataPath("clips/walk_normal.bvh");
  c.model_path = std::string(MOCAP_MODELS_DIR) + "/default.pt";
  c.methods = {"none"};
  c.lookaheads = {0};
  return c;
}

const PipelineMetrics& Row(const PipelineEvalReport& report, const std::string& method,
                           int lookahead) {
  for (const PipelineEvalRow& r : report.rows)
    if (r.method == method && r.lookahead == lookahead) return r.metrics;
  ADD_FAILURE() << "no row " << method << " L" << lookahead;
  static const PipelineMetrics none;
  return none;
}

TEST(EvaluatePipeline, CleanInputGivesASmallErrorAndNoiseRaisesIt) {
  PipelineEvalConfig clean = BaseConfig();
  clean.noise = SynthNoiseConfig::None();
  clean.spikes = false;
  const PipelineEvalReport exact = EvaluatePipeline(Clips(), clean);
  ASSERT_EQ(exact.rows.size(), 1u);
  const PipelineMetrics& e = Row(exact, "none", 0);
  EXPECT_EQ(e.frames, 120);
  EXPECT_DOUBLE_EQ(e.tracked_pct, 100.0);
  EXPECT_DOUBLE_EQ(e.bad_frame_pct, 0.0);
  // Triangulation + IK of exact projections: 1.4 mm and 1.5 degrees measured (the rig is
  // seeded; the headroom is for floating-point differences between builds).
  EXPECT_GT(e.mpjpe_mm, 0.0);
  EXPECT_LT(e.mpjpe_mm, 1.7);
  EXPECT_LT(e.angle_err_deg, 1.9);

  PipelineEvalConfig noisy = BaseConfig();
  noisy.noise.pixel_sigma_px = 6.0;
  noisy.spikes = true;
  noisy.noise.spike_rate = 0.1;
  const PipelineEvalReport report = EvaluatePipeline(Clips(), noisy);
  const PipelineMetrics& n = Row(report, "none", 0);
  EXPECT_EQ(n.frames, 120);
  EXPECT_GT(n.mpjpe_mm, 1.5 * e.mpjpe_mm);
  EXPECT_GT(n.angle_err_deg, e.angle_err_deg);
  EXPECT_GT(n.accel_mm, 2 * e.accel_mm);
  // 12.1 mm, 6.4 degrees measured; the README's 6 px row (210 dev files): 14.1 mm, 6.8 degrees.
  EXPECT_LT(n.mpjpe_mm, 14.5);
  EXPECT_LT(n.angle_err_deg, 7.5);
}

TEST(EvaluatePipeline, EightPixelsOfNoiseStillTrackEveryFrame) {
  // At 8 px the rig used to report every view below min_confidence (its confidence scale was
  // a fixed 3 px): nearly nothing triangulated and 90 % of the frames were lost.
  PipelineEvalConfig c = BaseConfig();
  c.noise.pixel_sigma_px = 8.0;
  const PipelineMetrics m = Row(EvaluatePipeline(Clips(), c), "none", 0);
  EXPECT_EQ(m.frames, 120);
  EXPECT_GE(m.tracked_pct, 99.0);
  // 17.8 mm, 8.9 degrees measured; the README's 8 px row (210 dev files): 20.2 mm, 9.1 degrees.
  EXPECT_LT(m.mpjpe_mm, 21.0);
  EXPECT_LT(m.angle_err_deg, 10.5);
}

// Tracking lost and found again: the filter starts a new segment, and the frames it still held
// (the lost stretch) come out first instead of being thrown away, so a filter with lookahead
// publishes every frame the unfiltered chain does.
TEST(EvaluatePipeline, ALookaheadLosesNoFrameWhenTrackingIsRegained) {
  PipelineEvalConfig c = BaseConfig();
  c.ring.num_cameras = 3;
  c.noise.frame_drop_prob = 0.45;  // often fewer than two views: tracking comes and goes
  c.methods = {"none", "gaussian", "butterworth"};
  c.lookaheads = {0, 4, 8};
  const PipelineEvalReport report = EvaluatePipeline(Clips(), c);
  const PipelineMetrics& none = Row(report, "none", 0);
  ASSERT_LT(none.tracked_pct, 100.0) << "the rig must lose the performer for this test";
  ASSERT_GT(none.tracked_pct, 50.0);
  for (const char* method : {"gaussian", "butterworth"}) {
    for (int lookahead : {4, 8}) {
      const PipelineMetrics& m = Row(report, method, lookahead);
      EXPECT_EQ(m.frames, none.frames) << method << " L" << lookahead;
      EXPECT_DOUBLE_EQ(m.tracked_pct, none.tracked_pct) << method << " L" << lookahead;
    }
  }
}

TEST(EvaluatePipeline, WritesTheIkOutputAsTheClipsTwin) {
  const std::string dir = ::testing::TempDir() + "/eval_pipeline_ik";
  std::filesystem::remove_all(dir);
  PipelineEvalConfig c = BaseConfig();
  c.write_ik_dir = dir;
  EvaluatePipeline(Clips(), c);
  for (const std::string& clip_path : Clips()) {
    const Bvh clip = ReadBvh(clip_path);
    const Bvh ik = ReadBvh(dir + "/" + std::filesystem::path(clip_path).filename().string());
    ASSERT_EQ(ik.motion.num_frames, clip.motion.num_frames);
    ASSERT_EQ(ik.skeleton.num_channels(), clip.skeleton.num_channels());
    EXPECT_EQ(ik.skeleton.name(1), clip.skeleton.name(1));
    // Measured, so not the clip, but near it: each joint's rotation a few degrees off (the
    // Euler triple may be another branch: the IK picks it from its own previous output).
    double sum = 0, exact = 0;
    int rotations = 0;
    LocalPose a, b;
    for (int t = 0; t < clip.motion.num_frames; ++t) {
      LocalPoseFromChannels(clip.skeleton, clip.motion.frame(t), &a);
      LocalPoseFromChannels(ik.skeleton, ik.motion.frame(t), &b);
      for (int j = 0; j < clip.skeleton.num_joints(); ++j) {
        const double d = GeodesicDistanceDeg(a.rotation[j], b.rotation[j]);
        sum += d;
        exact += d < 1e-6;
        ++rotations;
      }
    }
    // 16.4 and 10.2 degrees measured: mostly bone twists, which the keypoints do not pin.
    EXPECT_LT(sum / rotations, 25.0) << clip_path;
    EXPECT_LT(exact / rotations, 0.5) << clip_path;
  }
  // It is the output of method none: without it, nothing to write.
  c.methods = {"one_euro"};
  EXPECT_THROW(EvaluatePipeline(Clips(), c), InputError);
}

// The twins stand in for what the live pipeline hands the filter, so their Euler triples must
// come from the IK's own previous output, not from the ground truth. A clip that writes one
// joint a whole turn away (the same rotation) must not move the twin.
TEST(EvaluatePipeline, TheTwinsEulerBranchDoesNotComeFromTheClip) {
  const std::string root = ::testing::TempDir() + "/eval_pipeline_branch";
  std::filesystem::remove_all(root);
  std::filesystem::create_directories(root + "/clips");
  const std::string name = std::filesystem::path(Clips()[0]).filename().string();
  Bvh clip = ReadBvh(Clips()[0]);
  const std::vector<int> rotations = clip.skeleton.RotationChannelIndices();
  // A rotation channel of a joint below the hips: the first angle of the fourth rotating joint.
  const int turned = rotations.at(9);
  Bvh shifted = clip;
  for (int t = 0; t < shifted.motion.num_frames; ++t) shifted.motion.frame(t)[turned] += 360.0;
  WriteBvh(root + "/clips/" + name, shifted.skeleton, shifted.motion);

  PipelineEvalConfig c = BaseConfig();
  c.noise = SynthNoiseConfig::None();
  c.spikes = false;
  c.write_ik_dir = root + "/twins";
  EvaluatePipeline({root + "/clips/" + name}, c);
  const Bvh twin = ReadBvh(c.write_ik_dir + "/" + name);
  ASSERT_EQ(twin.motion.num_frames, clip.motion.num_frames);
  for (int t = 0; t < clip.motion.num_frames; ++t) {
    // Near the unshifted clip: the branch the IK finds by itself, a whole turn from the file's.
    EXPECT_NEAR(twin.motion.frame(t)[turned], clip.motion.frame(t)[turned], 30.0) << "frame " << t;
  }
}

TEST(EvaluatePipeline, SameSeedSameNumbersOtherSeedOthers) {
  PipelineEvalConfig c = BaseConfig();
  c.noise.pixel_sigma_px = 3.0;
  const PipelineMetrics a = Row(EvaluatePipeline(Clips(), c), "none", 0);
  c.threads = 2;  // files side by side: the same result
  const PipelineMetrics b = Row(EvaluatePipeline(Clips(), c), "none", 0);
  EXPECT_DOUBLE_EQ(a.mpjpe_mm, b.mpjpe_mm);
  EXPECT_DOUBLE_EQ(a.accel_mm, b.accel_mm);
  c.seed = 2;
  const PipelineMetrics other = Row(EvaluatePipeline(Clips(), c), "none", 0);
  EXPECT_NE(a.mpjpe_mm, other.mpjpe_mm);
}

// PipelineEvalConfig::smoothing_ms and ensemble_sigma_ms reach the model's filter stage (and
// only it): the smoothed model is steadier than the plain one at L = 8, the blended one at
// L = 4 (where the smoothing is off); a classical filter is as it was.
TEST(EvaluatePipeline, TheModelsSmoothingAndBlendReachItsFilterStage) {
  PipelineEvalConfig c = BaseConfig();
  c.noise.detector = SynthDetector::kRealistic;
  c.noise.noise_scale = 2;  // a noisy capture: the noise gate hands it to the network
  c.methods = {"model", "butterworth"};
  c.lookaheads = {4, 8};            // the smoothing takes a quarter of the lookahead at most
  EXPECT_EQ(c.smoothing_ms, 67.0);  // the config's defaults
  EXPECT_EQ(c.ensemble_sigma_ms, 20.0);
  c.smoothing_ms = c.ensemble_sigma_ms = 0;
  const PipelineEvalReport plain = EvaluatePipeline(Clips(), c);
  c.smoothing_ms = 50;
  c.ensemble_sigma_ms = 33;
  const PipelineEvalReport smoothed = EvaluatePipeline(Clips(), c);
  EXPECT_LT(Row(smoothed, "model", 8).accel_mm, 0.9 * Row(plain, "model", 8).accel_mm);
  EXPECT_LT(Row(smoothed, "model", 4).accel_mm, 0.9 * Row(plain, "model", 4).accel_mm);
  EXPECT_DOUBLE_EQ(Row(smoothed, "butterworth", 8).mpjpe_mm, Row(plain, "butterworth", 8).mpjpe_mm);
  // The JSON says how the model ran.
  const nlohmann::json ran = nlohmann::json::parse(smoothed.ToJson())["pipeline"];
  EXPECT_EQ(ran["model_smoothing_ms"], 50.0);
  EXPECT_EQ(ran["model_ensemble_sigma_ms"], 33.0);
  EXPECT_EQ(nlohmann::json::parse(plain.ToJson())["pipeline"]["model_smoothing_ms"], 0.0);
}

// The gate's ends reach the model's filter stage, streaming and offline: on a clean capture
// (scale 0.25) the default gate hands back the IK output, and without a gate the network
// moves it.
TEST(EvaluatePipeline, TheNoiseGateReachesTheModelStreamingAndOffline) {
  PipelineEvalConfig c = BaseConfig();
  c.noise.detector = SynthDetector::kRealistic;
  c.noise.noise_scale = 0.25;
  c.methods = {"none", "model", "model_offline"};
  c.lookaheads = {4};
  const PipelineEvalReport gated = EvaluatePipeline(Clips(), c);
  const double ik = Row(gated, "none", 0).mpjpe_mm;
  EXPECT_NEAR(Row(gated, "model", 4).mpjpe_mm, ik, 1e-9);
  EXPECT_NEAR(Row(gated, "model_offline", 4).mpjpe_mm, ik, 1e-9);
  c.noise_gate_low_px = c.noise_gate_high_px = c.noise_gate_causal_high_px = 0;
  const PipelineEvalReport open = EvaluatePipeline(Clips(), c);
  EXPECT_GT(std::abs(Row(open, "model", 4).mpjpe_mm - ik), 0.01);
  EXPECT_GT(std::abs(Row(open, "model_offline", 4).mpjpe_mm - ik), 0.01);
  const nlohmann::json j = nlohmann::json::parse(open.ToJson())["pipeline"];
  EXPECT_EQ(j["model_noise_gate_px"], nlohmann::json::array({0.0, 0.0, 0.0}));
}

TEST(EvaluatePipeline, JsonHasTheShapeOfEvalDenoise) {
  PipelineEvalConfig c = BaseConfig();
  c.methods = {"none", "one_euro", "model"};
  c.lookaheads = {0, 4};
  const PipelineEvalReport report = EvaluatePipeline(Clips(), c);
  const nlohmann::json j = nlohmann::json::parse(report.ToJson());
  EXPECT_EQ(j["data"]["files"], 2);
  EXPECT_EQ(j["data"]["frames"], 120);
  EXPECT_EQ(j["noise"]["pixel_sigma_px"], c.noise.pixel_sigma_px);
  EXPECT_EQ(j["noise"]["cameras"], 8);
  ASSERT_EQ(j["results"].size(), 5u);  // none once, the others at each lookahead
  EXPECT_EQ(j["results"][0]["method"], "none");
  EXPECT_EQ(j["results"][4]["method"], "model");
  EXPECT_EQ(j["results"][4]["lookahead"], 4);
  for (const nlohmann::json& r : j["results"]) {
    for (const char* key : {"mpjpe_mm", "slow_error_mm", "angle_err_deg", "accel_mm"}) {
      ASSERT_TRUE(r.contains(key)) << key;
      EXPECT_GT(r[key].get<double>(), 0.0) << r["method"] << " " << key;
    }
    EXPECT_LT(r["slow_error_mm"].get<double>(), r["mpjpe_mm"].get<double>()) << r["method"];
    ASSERT_TRUE(r.contains("bad_frame_pct"));
    EXPECT_GE(r["bad_frame_pct"].get<double>(), 0.0);
    EXPECT_LE(r["bad_frame_pct"].get<double>(), 100.0);
  }
  const auto& joints = report.angle_joints;
  // Joints the keypoints constrain: the whole orientation of the hips, chest, head and feet;
  // only the direction of the bones (arms, legs) carrying keypoints on one line; nothing of
  // the hands (no finger keypoints) or of joint_Root (above the IK's free root).
  auto has = [&](const std::string& name) {
    return std::find(joints.begin(), joints.end(), name) != joints.end();
  };
  EXPECT_TRUE(has("Hips"));
  EXPECT_TRUE(has("Head"));
  EXPECT_TRUE(has("Foot_L"));
  EXPECT_TRUE(has("UpperArm_L (direction)"));
  EXPECT_TRUE(has("LowerLeg_R (direction)"));
  EXPECT_FALSE(has("Hand_L") || has("Hand_L (direction)"));
  EXPECT_FALSE(has("joint_Root") || has("joint_Root (direction)"));
  // Filters smooth the IK's jitter: less acceleration error than none.
  EXPECT_LT(Row(report, "one_euro", 4).accel_mm, Row(report, "none", 0).accel_mm);
}

// The IK output's error by its joint confidence: bands of equal count in order of confidence,
// together the keypoints of the `none` row and its error; on 4 cameras the least confident
// keypoints (seen by the fewest views) are the worst.
TEST(EvaluatePipeline, TheErrorByConfidenceSplitsTheIkOutputsKeypointsIntoOrderedBands) {
  PipelineEvalConfig c = BaseConfig();
  c.ring.num_cameras = 4;
  c.noise.detector = SynthDetector::kRealistic;
  c.methods = {"none", "butterworth"};
  c.confidence_bands = 4;
  const PipelineEvalReport report = EvaluatePipeline(Clips(), c);
  const PipelineMetrics& none = Row(report, "none", 0);
  ASSERT_EQ(report.confidence_bands.size(), 4u);
  int64_t keypoints = 0;
  double error = 0, slow = 0;
  for (size_t b = 0; b < report.confidence_bands.size(); ++b) {
    const ConfidenceBand& band = report.confidence_bands[b];
    EXPECT_LE(band.confidence_min, band.confidence_max) << b;
    if (b > 0) {
      EXPECT_LE(report.confidence_bands[b - 1].confidence_max, band.confidence_min) << b;
    }
    EXPECT_NEAR(band.keypoints, report.confidence_bands[0].keypoints, 1) << b;
    EXPECT_GT(band.fast_error_mm, 0.0) << b;
    EXPECT_LT(band.slow_error_mm, band.mpjpe_mm) << b;
    keypoints += band.keypoints;
    error += band.mpjpe_mm * static_cast<double>(band.keypoints);
    slow += band.slow_error_mm * static_cast<double>(band.keypoints);
  }
  // Every tracked keypoint once: 120 frames of 26 bound keypoints.
  EXPECT_EQ(keypoints, 120 * 26 * none.tracked_pct / 100);
  EXPECT_NEAR(error / static_cast<double>(keypoints), none.mpjpe_mm, 1e-4);
  EXPECT_NEAR(slow / static_cast<double>(keypoints), none.slow_error_mm, 1e-4);
  // Measured: 25.1 mm in the least confident quarter, 20.8 in the most.
  EXPECT_GT(report.confidence_bands.front().mpjpe_mm,
            1.1 * report.confidence_bands.back().mpjpe_mm);
  const nlohmann::json j = nlohmann::json::parse(report.ToJson());
  ASSERT_EQ(j["ik_error_by_confidence"].size(), 4u);
  EXPECT_EQ(j["ik_error_by_confidence"][0]["keypoints"], report.confidence_bands[0].keypoints);
  // Not asked for: not measured, and not in the JSON.
  c.confidence_bands = 0;
  EXPECT_FALSE(nlohmann::json::parse(EvaluatePipeline(Clips(), c).ToJson())
                   .contains("ik_error_by_confidence"));
  // It is the IK output's: without the method none there is nothing to measure.
  c.confidence_bands = 4;
  c.methods = {"butterworth"};
  EXPECT_THROW(EvaluatePipeline(Clips(), c), InputError);
}

// The reprojection figure: the output keypoints projected into each camera against the
// performer's own detection there. With white detector noise of sigma px it is about the
// median of a 2D Gaussian's radius, 1.18 sigma (the IK fits the skeleton to many views, so its
// keypoints sit nearer the truth than any one detection); the distractor's detections, which
// spikes bring, are not taken for the performer's.
TEST(EvaluatePipeline, TheReprojectionIsTheOutputsPixelDistanceFromThePerformersDetections) {
  PipelineEvalConfig c = BaseConfig();
  c.noise = SynthNoiseConfig::None();
  c.spikes = false;
  c.methods = {"none", "gaussian"};
  c.lookaheads = {4};
  const PipelineEvalReport exact = EvaluatePipeline(Clips(), c);
  ASSERT_TRUE(Row(exact, "none", 0).reprojection_px.has_value());
  const double clean = *Row(exact, "none", 0).reprojection_px;
  c.noise.pixel_sigma_px = 2.0;
  c.noise.sigma_spread = 0.0;
  const PipelineEvalReport two = EvaluatePipeline(Clips(), c);
  c.noise.pixel_sigma_px = 4.0;
  const PipelineEvalReport four = EvaluatePipeline(Clips(), c);
  c.spikes = true;
  c.noise.spike_rate = 0.2;
  const PipelineEvalReport spiked = EvaluatePipeline(Clips(), c);
  const double at2 = *Row(two, "none", 0).reprojection_px;
  const double at4 = *Row(four, "none", 0).reprojection_px;
  const double with_spikes = *Row(spiked, "none", 0).reprojection_px;
  std::printf("reprojection: exact %.3f px, 2 px %.3f, 4 px %.3f, 4 px with spikes %.3f\n", clean,
              at2, at4, with_spikes);
  EXPECT_LT(clean, 0.5);
  EXPECT_NEAR(at2, 1.18 * 2.0, 0.25 * 2.0);
  EXPECT_NEAR(at4 / at2, 2.0, 0.25);
  EXPECT_NEAR(with_spikes, at4, 0.1 * at4);
  // A filter moves the keypoints off the detections a little, and every method is measured.
  ASSERT_TRUE(Row(four, "gaussian", 4).reprojection_px.has_value());
  EXPECT_GT(*Row(four, "gaussian", 4).reprojection_px, 0.0);
  const nlohmann::json j = nlohmann::json::parse(four.ToJson());
  EXPECT_NEAR(j["results"][0]["reprojection_px"].get<double>(), at4, 1e-9);
  // Without cameras there is nothing to project into.
  c.truth_poses = true;
  const PipelineEvalReport truth = EvaluatePipeline(Clips(), c);
  EXPECT_FALSE(Row(truth, "none", 0).reprojection_px.has_value());
  EXPECT_TRUE(nlohmann::json::parse(truth.ToJson())["results"][0]["reprojection_px"].is_null());
}

// The slow error keeps what a smoother cannot tell from motion and drops what it can: a
// constant offset stays whole, a frame-to-frame alternation vanishes, untracked frames do
// not count and do not dilute their neighbours.
TEST(SlowError, KeepsAnOffsetDropsAnAlternationAndSkipsUntrackedFrames) {
  const Eigen::Vector3d offset(0.003, -0.004, 0);  // 5 mm
  std::vector<std::vector<Eigen::Vector3d>> constant(40, {offset, offset});
  EXPECT_NEAR(SlowErrorSum(constant, 3.0), 80 * 0.005, 1e-12);

  std::vector<std::vector<Eigen::Vector3d>> alternating;
  for (int t = 0; t < 40; ++t) alternating.push_back({(t % 2 ? 1.0 : -1.0) * offset});
  // Inside, the Gaussian of 3 frames averages +-5 mm to nearly nothing; at the ends the
  // truncated kernel leaves a little.
  EXPECT_LT(SlowErrorSum(alternating, 3.0), 0.05 * 40 * 0.005);
  EXPECT_GT(SlowErrorSum(alternating, 0.3), 0.9 * 40 * 0.005);  // narrower than a frame: whole

  // Frames 10 and 11 untracked: 38 frames count, their neighbours still average 5 mm.
  std::vector<std::vector<Eigen::Vector3d>> gap(constant);
  gap[10].clear();
  gap[11].clear();
  EXPECT_NEAR(SlowErrorSum(gap, 3.0), 76 * 0.005, 1e-12);
}

// The true poses straight into the filter stage: unfiltered output is the truth itself, so
// frames are matched to their own truth (frame numbers through the filter's delay, both
// skeletons' keypoints alike); a smoothing filter moves away from it.
TEST(EvaluatePipeline, TruthPosesUnfilteredAreExact) {
  PipelineEvalConfig c = BaseConfig();
  c.truth_poses = true;
  c.methods = {"none", "gaussian"};
  c.lookaheads = {4};
  const PipelineEvalReport report = EvaluatePipeline(Clips(), c);
  const PipelineMetrics& none = Row(report, "none", 0);
  EXPECT_LT(none.mpjpe_mm, 1e-3);
  EXPECT_LT(none.angle_err_deg, 1e-3);
  EXPECT_DOUBLE_EQ(none.tracked_pct, 100.0);
  const PipelineMetrics& gaussian = Row(report, "gaussian", 4);
  EXPECT_GT(gaussian.mpjpe_mm, 0.1);
  EXPECT_DOUBLE_EQ(gaussian.tracked_pct, 100.0);
}

// A clip that writes a position channel on every joint, holding its offset, is the rest pose's
// skeleton (it was refused: "skeleton has 132 channels, the rest pose 72").
TEST(EvaluatePipeline, PositionChannelsThatRepeatTheOffsetsBindToTheRestPose) {
  PipelineEvalConfig c = BaseConfig();
  c.truth_poses = true;
  const PipelineEvalReport report =
      EvaluatePipeline({test::DataPath("bvh/wave_left_original_20f.bvh")}, c);
  const PipelineMetrics& none = Row(report, "none", 0);
  EXPECT_LT(none.mpjpe_mm, 1e-2);
  EXPECT_DOUBLE_EQ(none.tracked_pct, 100.0);
}

TEST(EvaluatePipeline, ARestPoseWithNoFramesIsRefusedNamingIt) {
  PipelineEvalConfig c = BaseConfig();
  const std::string text = ReadFileText(c.rest_pose_path);
  c.rest_pose_path = ::testing::TempDir() + "/rest_no_frames.bvh";
  std::ofstream(c.rest_pose_path) << text.substr(0, text.find("Frames:"))
                                  << "Frames: 0\nFrame Time: 0.0333333\n";
  try {
    EvaluatePipeline(Clips(), c);
    FAIL() << "accepted";
  } catch (const InputError& e) {
    EXPECT_EQ(e.source(), c.rest_pose_path);
    EXPECT_NE(std::string(e.what()).find("no frames"), std::string::npos) << e.what();
  }
}

TEST(EvaluatePipeline, AFileOfAnotherSkeletonIsNamed) {
  PipelineEvalConfig c = BaseConfig();
  try {
    EvaluatePipeline({Clips()[0], test::DataPath("bvh/tiny.bvh")}, c);
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("tiny.bvh: skeleton does not fit the keypoint map"),
              std::string::npos)
        << e.what();
  }
}

TEST(EvaluatePeople, ThreePerformersAreFollowedUnderOneIdentityEach) {
  // The first clip (90 frames, performer 0) sets the rig's length; the others play from their
  // own start frames (a 30-frame clip starts over three times: someone new each time).
  const std::vector<std::string> files = {test::DataPath("bvh/walk_turn_left_90f.bvh"),
                                          test::ShippedDataPath("clips/walk_normal.bvh"),
                                          test::ShippedDataPath("clips/wave_both_hands.bvh")};
  PipelineEvalConfig c = BaseConfig();
  c.methods = {"none", "butterworth"};
  c.lookaheads = {4};
  PeopleEvalConfig people;
  people.subjects = 3;
  people.people.ghost_rate = 0.05;
  const PeopleEvalReport report = EvaluatePeople(files, c, people);
  EXPECT_EQ(report.groups, 1);
  EXPECT_EQ(report.frames, 90);
  ASSERT_EQ(report.rows.size(), 2u);
  for (const PeopleEvalRow& r : report.rows) {
    const MultiPersonMetrics& m = r.metrics;
    EXPECT_GT(m.truth_frames, 200) << r.method;
    EXPECT_EQ(m.id_switches, 0) << r.method;
    EXPECT_LT(m.false_pct, 1.0) << r.method;  // ghosts never became anyone
    EXPECT_LT(m.missed_pct, 10.0) << r.method;
    EXPECT_LT(m.mpjpe_mm, 40.0) << r.method;
  }
  // The group's own figures: here the only group's, so the totals.
  ASSERT_EQ(report.per_group.size(), 1u);
  EXPECT_EQ(report.per_group[0].files, files);
  ASSERT_EQ(report.per_group[0].runs.size(), report.rows.size());
  for (size_t r = 0; r < report.rows.size(); ++r) {
    EXPECT_EQ(report.per_group[0].runs[r].truth_frames, report.rows[r].metrics.truth_frames);
    EXPECT_EQ(report.per_group[0].runs[r].matched, report.rows[r].metrics.matched);
    EXPECT_EQ(report.per_group[0].runs[r].id_switches, report.rows[r].metrics.id_switches);
  }
  const nlohmann::json j = nlohmann::json::parse(report.ToJson());
  EXPECT_EQ(j["data"]["subjects"], 3);
  EXPECT_EQ(j["results"][0]["method"], "none");
  EXPECT_TRUE(j["results"][0].contains("mota"));
  ASSERT_EQ(j["groups"].size(), 1u);
  EXPECT_EQ(j["groups"][0]["files"][2], "wave_both_hands.bvh");
  EXPECT_EQ(j["groups"][0]["results"][1]["method"], "butterworth");
  // Fewer files than one group: refused, naming the count.
  EXPECT_THROW(EvaluatePeople({files[0], files[1]}, c, people), InputError);
}

}  // namespace
}  // namespace mocap
