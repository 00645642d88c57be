// Synthetic rig -> mocapd -> subscriber, over loopback sockets: the whole pipeline.
#include "service/sources/synthetic_source.h"

#include <gtest/gtest.h>

#include <map>

#include "ik/fk.h"
#include "ik/keypoint_map.h"
#include "service/clients/cpp/client.h"
#include "service/daemon.h"
#include "service/output/skeleton_wire.h"
#include "tests/service/daemon_fixture.h"
#include "tests/service/test_util.h"

namespace mocap {
namespace {

// Synthetic rig -> mocapd -> subscriber with the filter stage set to `filter` (lookahead
// `lookahead`), the clip streamed at `speed` times its rate; checks sequence, skeleton and the
// keypoints' error against the rig's ground truth (mean, mm) to be under `max_mpjpe_mm`.
void CheckAgainstGroundTruth(const std::string& filter, int lookahead, double speed,
                             double max_mpjpe_mm,
                             SynthDetector detector = SynthDetector::kWhite) {
  Config config = test::SyntheticConfig(speed);
  config.input.synthetic.detector = detector;
  config.filter.kind = filter;
  config.filter.lookahead = lookahead;
  config.input.synthetic.max_frames = 90;
  Daemon daemon(config);
  daemon.Bind();
  Client client(test::ClientFor(daemon));
  std::this_thread::sleep_for(
      std::chrono::milliseconds(300));  // the subscription reaches the server
  daemon.Start();
  std::vector<pb::Frame> frames;
  test::WaitFor([&] {
    while (auto e = client.Next(10))
      if (e->kind == ClientEvent::kFrame) frames.push_back(*e->frame);
    return daemon.finished() && frames.size() >= 85;
  });
  ASSERT_TRUE(daemon.WaitFinished(30000));
  ASSERT_GE(frames.size(), 80u);
  for (size_t i = 1; i < frames.size(); ++i) {
    EXPECT_EQ(frames[i].sequence(), frames[i - 1].sequence() + 1);
    EXPECT_GT(frames[i].frame_number(), frames[i - 1].frame_number());
  }
  const pb::SkeletonDef* def = client.skeleton("actor");
  ASSERT_NE(def, nullptr);
  EXPECT_EQ(def->joint_names_size(), daemon.skeleton().num_joints());
  EXPECT_EQ(client.info().source(), "synthetic");

  // Ground truth: the same rig, built from the same config, frame by frame.
  std::unique_ptr<SyntheticRig> rig =
      MakeSyntheticRig(config.input.synthetic, config.skeleton.keypoint_map, /*start_time_ns=*/0);
  std::map<int64_t, std::vector<double>> truth;
  SynthFrame synth;
  while (static_cast<int>(truth.size()) < 90 && rig->Next(&synth))
    truth[synth.frame_number] = synth.channels;

  // Compared where the keypoints sit (what the pipeline measures), through the keypoint map on
  // each skeleton: the received one in metres, the truth in the clip's centimetres.
  const Skeleton wire_skeleton = SkeletonFromDef(*def, 1.0);
  const Skeleton& truth_skeleton = rig->skeleton();
  const KeypointMap truth_map = LoadKeypointMap(config.skeleton.keypoint_map, truth_skeleton);
  KeypointMap wire_map = LoadKeypointMap(config.skeleton.keypoint_map, wire_skeleton);
  wire_map.skeleton_unit_m = 1.0;
  for (KeypointBinding& b : wire_map.bindings) b.offset *= truth_map.skeleton_unit_m;
  LocalPose local;
  WorldPose received, expected;
  std::vector<Eigen::Vector3d> received_kp, expected_kp;
  double error_sum = 0;
  int points = 0, tracked = 0;
  for (const pb::Frame& frame : frames) {
    ASSERT_EQ(frame.subjects_size(), 1);
    const pb::SubjectPose& pose = frame.subjects(0);
    EXPECT_GE(pose.views(), 2u);
    if (pose.tracking() == pb::TRACKING_LOST) continue;
    // Per-stage latency of a solved frame: the stages took time, the frame waited in queues.
    EXPECT_GT(frame.latency().triangulate_ns(), 0);
    EXPECT_GT(frame.latency().ik_ns(), 0);
    EXPECT_GT(frame.latency().pipeline_ns(), frame.latency().ik_ns());
    EXPECT_GT(frame.publish_time_ns(), frame.capture_time_ns() - 1000000000);
    ++tracked;
    ASSERT_TRUE(truth.count(frame.frame_number())) << frame.frame_number();
    ASSERT_TRUE(LocalPoseFromWire(wire_skeleton, *def, pose, 1.0, &local));
    ForwardKinematics(wire_skeleton, local, &received);
    ForwardKinematics(truth_skeleton, truth[frame.frame_number()].data(), &expected);
    KeypointsFromPose(wire_map, received, &received_kp);
    KeypointsFromPose(truth_map, expected, &expected_kp);
    for (size_t k = 0; k < expected_kp.size(); ++k) {
      if (!truth_map.bindings[k].bound()) continue;
      error_sum += (received_kp[k] - expected_kp[k]).norm();
      ++points;
    }
  }
  EXPECT_GE(tracked, static_cast<int>(frames.size()) - 2);
  ASSERT_GT(points, 0);
  const double mpjpe_mm = 1000 * error_sum / points;
  testing::Test::RecordProperty("mpjpe_mm", std::to_string(mpjpe_mm));
  EXPECT_LT(mpjpe_mm, max_mpjpe_mm) << "keypoint position error against the rig's ground truth";
  EXPECT_GT(mpjpe_mm, 0.0);
}

TEST(SyntheticSource, FramesArriveInSequenceWithTheSkeletonAndMatchTheGroundTruth) {
  // The white detector at 1 px: the accuracy of triangulation + IK alone.
  CheckAgainstGroundTruth("none", 0, 2.0, 15.0);
}

TEST(SyntheticSource, TheRealisticDetectorIsTrackedThroughTheDaemon) {
  // The embedded default's detector: errors about 3 % of the person's image height, so the IK
  // output is several times the white rig's error (16 mm over 100 train files of the shared
  // data at 8 cameras, `mocap eval-pipeline`), yet every frame is tracked.
  CheckAgainstGroundTruth("none", 0, 2.0, 40.0, SynthDetector::kRealistic);
}

TEST(SyntheticSource, TheRigConfigCarriesTheDetectorModel) {
  SyntheticInputConfig c;
  c.detector = SynthDetector::kWhite;
  c.noise_scale = 2.5;
  c.realistic.drift_time_s = 0.7;
  c.noise_px = 3.0;
  SyntheticRigConfig rig = MakeSyntheticRigConfig(c, 0);
  EXPECT_EQ(rig.noise.detector, SynthDetector::kWhite);
  EXPECT_DOUBLE_EQ(rig.noise.noise_scale, 2.5);
  EXPECT_DOUBLE_EQ(rig.noise.drift_time_s, 0.7);
  EXPECT_DOUBLE_EQ(rig.noise.pixel_sigma_px, 3.0);
  EXPECT_EQ(MakeSyntheticRigConfig(SyntheticInputConfig{}, 0).noise.detector,
            SynthDetector::kRealistic);
}

// The embedded default's filter: the bundled model (trained at 30 fps, so the clip's own rate).
// With the white detector at 1 px (nearly clean input) it smooths more than it needs to: ~43 mm against ~3 mm
// without a filter. Before the IK started from the skeleton file's rest pose, the spine's
// free twist gave the network angles unlike any it was trained on and the error was ~415 mm.
TEST(SyntheticSource, TheBundledModelStaysNearTheGroundTruth) {
  CheckAgainstGroundTruth("model", 4, 1.0, 60.0);
}

}  // namespace
}  // namespace mocap
