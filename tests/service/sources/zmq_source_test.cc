// Detectors over ZeroMQ -> mocapd: the test plays the detectors (the synthetic rig's views as
// Keypoints2D messages on kp2d/<camera>), so it decides which camera stops and what garbage
// arrives.
#include "service/sources/zmq_source.h"

#include <gtest/gtest.h>

#include <cmath>
#include <zmq.hpp>

#include "capture/keypoint_message.h"
#include "capture/synthetic_rig.h"
#include "mocap.pb.h"
#include "service/clients/cpp/client.h"
#include "service/daemon.h"
#include "service/sources/kp2d_zmq.h"
#include "service/sources/synthetic_source.h"
#include "tests/service/daemon_fixture.h"
#include "tests/service/test_util.h"

namespace mocap {
namespace {

class FakeDetectors {
 public:
  FakeDetectors() : pub_(context_, zmq::socket_type::xpub) {
    pub_.set(zmq::sockopt::linger, 0);
    pub_.set(zmq::sockopt::sndhwm, 10000);
    pub_.bind("tcp://127.0.0.1:*");
  }
  std::string endpoint() { return pub_.get(zmq::sockopt::last_endpoint); }
  // Waits until `count` subscriptions arrived (one per camera topic).
  bool WaitSubscriptions(int count) {
    pub_.set(zmq::sockopt::rcvtimeo, 10000);
    for (int i = 0; i < count; ++i) {
      zmq::message_t m;
      if (!pub_.recv(m)) return false;
    }
    return true;
  }
  void Send(const std::string& bytes) { pub_.send(zmq::buffer(bytes), zmq::send_flags::none); }
  void SendView(const CameraFrame2D& view, const Rig& rig) {
    Send(KeypointTopic(rig.cameras[view.camera].name) + '\0' + SerializeKeypoints2D(view, rig));
  }

 private:
  zmq::context_t context_{1};
  zmq::socket_t pub_;
};

struct Fixture {
  SyntheticInputConfig synth;
  std::unique_ptr<SyntheticRig> rig;
  Config config;
  FakeDetectors detectors;

  Fixture() {
    config = test::SyntheticConfig();
    synth = config.input.synthetic;
    synth.camera_drop = 0;  // the test decides which views go missing
    rig = MakeSyntheticRig(synth, config.skeleton.keypoint_map, 0);
    const std::string dir = test::TempDir("zmq");
    config.input.calibration = dir + "/rig.toml";
    WriteCalibration(config.input.calibration, rig->rig());
    config.input.source = SourceKind::kZmq;
    config.input.fps = 30;
    config.input.zmq.max_message_bytes = 64 * 1024;
    for (const std::string& name : rig->rig().Names())
      config.input.zmq.cameras.push_back({name, detectors.endpoint()});
  }
};

std::vector<pb::Frame> Drain(Client& client) {
  std::vector<pb::Frame> frames;
  while (auto e = client.Next(1))
    if (e->kind == ClientEvent::kFrame) frames.push_back(*e->frame);
  return frames;
}

TEST(ZmqSource, CameraThatStopsLeavesFewerViewsAndStatusSaysSo) {
  Fixture f;
  Daemon daemon(f.config);
  daemon.Start();
  ASSERT_TRUE(f.detectors.WaitSubscriptions(f.rig->rig().size()));
  Client client(test::ClientFor(daemon));
  const int stopped = 2;  // cam_03
  SynthFrame frame;
  std::vector<pb::Frame> before, after;
  for (int i = 0; i < 120; ++i) {
    ASSERT_TRUE(f.rig->Next(&frame));
    for (const CameraFrame2D& view : frame.views)
      if (i < 40 || view.camera != stopped) f.detectors.SendView(view, f.rig->rig());
    std::this_thread::sleep_for(std::chrono::milliseconds(15));
    for (pb::Frame& out : Drain(client)) (i < 45 ? before : after).push_back(std::move(out));
  }
  ASSERT_TRUE(test::WaitFor([&] {
    for (pb::Frame& out : Drain(client)) after.push_back(std::move(out));
    return after.size() >= 60;
  }));
  ASSERT_GE(before.size(), 20u);
  int full_views = 0;
  for (const pb::Frame& out : before) full_views += out.subjects(0).views() == 8;
  // A few sets may close before a late view, as after the stop (a loaded machine delays some).
  EXPECT_GE(full_views, static_cast<int>(before.size()) - 5);
  // Publishing goes on with seven views, tracked but degraded.
  int seven = 0, degraded = 0;
  for (const pb::Frame& out : after) {
    seven += out.subjects(0).views() == 7;
    degraded += out.subjects(0).tracking() == pb::TRACKING_DEGRADED;
  }
  EXPECT_GE(seven, static_cast<int>(after.size()) - 5);
  EXPECT_GE(degraded, seven - 5);
  for (size_t i = 1; i < after.size(); ++i) EXPECT_GT(after[i].sequence(), after[i - 1].sequence());

  const auto status = client.Status(5000);
  ASSERT_TRUE(status.has_value());
  ASSERT_EQ(status->cameras_size(), 8);
  EXPECT_FALSE(status->cameras(stopped).active()) << status->cameras(stopped).DebugString();
  EXPECT_EQ(status->cameras(stopped).name(), "cam_03");
  EXPECT_GT(status->cameras(stopped).last_frame_age_ns(), 1000000000);
  EXPECT_LE(status->active_cameras(), 7u);
  EXPECT_GT(status->stats().incomplete_sets(), 50u);
}

TEST(ZmqSource, BadMessagesAreCountedAndDroppedNeverFatal) {
  Fixture f;
  Daemon daemon(f.config);
  daemon.Start();
  ASSERT_TRUE(f.detectors.WaitSubscriptions(f.rig->rig().size()));
  const Rig& rig = f.rig->rig();
  SynthFrame frame;
  ASSERT_TRUE(f.rig->Next(&frame));
  pb::Keypoints2D good;
  ToMessage(frame.views[0], rig, &good);
  const std::string topic = KeypointTopic("cam_01") + '\0';

  f.detectors.Send(topic + "\xff\xfe not protobuf at all");  // malformed
  f.detectors.Send(topic);                                   // empty payload: no camera -> invalid
  // (a frame without the topic's 0 byte never passes the "kp2d/cam_01\0" subscription)
  f.detectors.Send(topic + std::string(100 * 1024, 'x'));  // oversized
  pb::Keypoints2D coco = good;
  coco.set_layout("COCO_17");
  f.detectors.Send(topic + coco.SerializeAsString());  // wrong layout
  pb::Keypoints2D short_person = good;
  short_person.mutable_people(0)->mutable_keypoints()->Truncate(10);
  f.detectors.Send(topic + short_person.SerializeAsString());  // wrong layout size
  pb::Keypoints2D nan = good;
  nan.mutable_people(0)->set_keypoints(4, std::nanf(""));
  f.detectors.Send(topic + nan.SerializeAsString());  // invalid value
  pb::Keypoints2D stranger = good;
  stranger.set_camera("cam_99");
  f.detectors.Send(topic + stranger.SerializeAsString());  // unknown camera
  pb::Keypoints2D other = good;
  other.set_camera("cam_02");
  f.detectors.Send(topic + other.SerializeAsString());  // topic names another camera
  // And then real frames: the pipeline is unharmed.
  for (int i = 0; i < 20; ++i) {
    if (i > 0) {
      ASSERT_TRUE(f.rig->Next(&frame));
    }
    for (const CameraFrame2D& view : frame.views) f.detectors.SendView(view, rig);
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  Client client(test::ClientFor(daemon));
  const std::optional<pb::Status> status =
      test::WaitForStatus(client, [](const pb::Status& s) { return s.stats().frames_in() >= 160; });
  ASSERT_TRUE(status && status->stats().frames_in() >= 160)
      << (status ? status->DebugString() : "no status");
  const pb::PipelineStats& s = status->stats();
  EXPECT_EQ(s.malformed_messages(), 1u);
  EXPECT_EQ(s.oversized_messages(), 1u);
  EXPECT_EQ(s.wrong_layout_messages(), 2u);
  EXPECT_EQ(s.invalid_messages(), 4u);
  EXPECT_EQ(s.frames_in(), 160u);
  EXPECT_GE(status->last_sequence(), 15u);
}

TEST(ZmqSource, AFloodIsDroppedOldestFirstAndCounted) {
  Fixture f;
  f.config.pipeline.input_queue = 8;
  // What is dropped here is the daemon's input, not its output: the publisher and the
  // subscriber queue every frame the flood makes (with their default queues, a subscriber busy
  // in a status request while the last frames went out lost them, and the test with them).
  f.config.publish.send_hwm = 100000;
  Daemon daemon(f.config);
  daemon.Start();
  ASSERT_TRUE(f.detectors.WaitSubscriptions(f.rig->rig().size()));
  // 300 frames of 8 views at once: far more than the pipeline solves in the time they take to
  // arrive.
  SynthFrame frame;
  for (int i = 0; i < 300; ++i) {
    ASSERT_TRUE(f.rig->Next(&frame));
    for (const CameraFrame2D& view : frame.views) f.detectors.SendView(view, f.rig->rig());
  }
  ClientOptions options = test::ClientFor(daemon);
  options.receive_hwm = 100000;
  Client client(options);
  // Everything is either processed or dropped, and the daemon still answers. The frames are
  // read meanwhile: a subscriber that does not read has ZeroMQ drop the newest beyond its
  // queue (the client's receive_hwm), and the newest are what this test looks for.
  std::optional<pb::Status> status;
  ASSERT_TRUE(test::WaitFor([&] {
    while (client.Next(1)) {
    }
    status = client.Status(2000);
    return status && status->stats().frames_in() + status->stats().input_queue_drops() +
                             status->stats().late_frames() + status->stats().duplicate_frames() +
                             status->stats().overflow_frames() >=
                         2400;
  })) << (status ? status->DebugString() : "no status");
  EXPECT_GT(status->stats().input_queue_drops(), 0u) << status->DebugString();
  EXPECT_LT(status->stats().frames_in(), 2400u);
  // Drop-oldest: the newest frames survive, the last one published is among the last sent.
  const int64_t last_sent = frame.frame_number;
  ASSERT_TRUE(test::WaitFor([&] {
    while (client.Next(10)) {
    }
    return client.synced() && client.last_frame().frame_number() >= last_sent - 5;
  })) << "last published frame "
      << client.last_frame().frame_number() << ", last sent " << last_sent;
}

}  // namespace
}  // namespace mocap
