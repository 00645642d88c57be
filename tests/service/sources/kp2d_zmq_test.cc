#include "service/sources/kp2d_zmq.h"

#include <gtest/gtest.h>

#include <chrono>
#include <thread>

#include "capture/synthetic_rig.h"
#include "mocap.pb.h"

namespace mocap {
namespace {

Rig TwoCameras() {
  RingRigConfig config;
  config.num_cameras = 2;
  config.radius_m = 4.0;
  Rig rig = MakeRingRig(config);
  rig.cameras[0].name = "cam_1";
  rig.cameras[1].name = "cam_10";
  return rig;
}

CameraFrame2D Frame(int camera, int64_t n) {
  CameraFrame2D f;
  f.camera = camera;
  f.frame_number = n;
  f.capture_time_ns = n * 1000;
  f.Resize(&Halpe26(), 1);
  for (int k = 0; k < 26; ++k) f.person(0)[k] = Keypoint2D{10.0f * k, 20.0f, 0.9f};
  return f;
}

TEST(Kp2dTopics, JoinAndSplit) {
  EXPECT_EQ(KeypointTopic("cam_01"), "kp2d/cam_01");
  const std::string frame = JoinTopic("kp2d/a", std::string("\x08\x00\x01", 3));
  EXPECT_EQ(frame.size(), 6u + 1 + 3);
  std::string_view topic, payload;
  ASSERT_TRUE(SplitTopic(frame, &topic, &payload));
  EXPECT_EQ(topic, "kp2d/a");
  EXPECT_EQ(payload, std::string_view("\x08\x00\x01", 3));
  EXPECT_FALSE(SplitTopic("no zero here", &topic, &payload));
}

TEST(Kp2dZmq, PublishSubscribeOneTopicPerCamera) {
  zmq::context_t context(1);
  const Rig rig = TwoCameras();
  // The subscriber's rig knows cam_1 only: cam_10's topic must not leak through the prefix.
  Rig one = rig;
  one.cameras.resize(1);
  Keypoints2DDecoder decoder(one, Halpe26(),
                             DecoderOptions{2.0, [](const std::string&) {}, 1'000'000'000});
  KeypointPublisher publisher(context, "inproc://kp2d-test");
  int64_t fake_now = 5'000;
  KeypointSubscriber subscriber(context, "inproc://kp2d-test", decoder, [&] { return fake_now; });

  // Subscriptions travel asynchronously: publish until the first frame gets through.
  CameraFrame2D got;
  bool joined = false;
  for (int i = 0; i < 200 && !joined; ++i) {
    publisher.PublishFrame(Frame(0, 0), rig);
    joined = subscriber.Receive(10, &got) == KeypointSubscriber::Result::kFrame;
  }
  ASSERT_TRUE(joined);
  while (subscriber.Receive(50, &got) != KeypointSubscriber::Result::kTimeout) {
  }

  publisher.PublishFrame(Frame(1, 7), rig);  // cam_10: not subscribed
  publisher.PublishFrame(Frame(0, 8), rig);
  publisher.Publish(KeypointTopic("cam_1"), "\xff\xff garbage");
  fake_now = 9'000;
  ASSERT_EQ(subscriber.Receive(1000, &got), KeypointSubscriber::Result::kFrame);
  EXPECT_EQ(got.camera, 0);
  EXPECT_EQ(got.frame_number, 8);
  EXPECT_EQ(got.arrival_time_ns, 9'000);
  EXPECT_FLOAT_EQ(got.person(0)[3].x, 30.0f);
  const uint64_t malformed_before = decoder.stats().dropped_for(DropReason::kMalformed);
  EXPECT_EQ(subscriber.Receive(1000, &got), KeypointSubscriber::Result::kDropped);
  EXPECT_EQ(decoder.stats().dropped_for(DropReason::kMalformed), malformed_before + 1);
  EXPECT_EQ(subscriber.Receive(100, &got), KeypointSubscriber::Result::kTimeout);
}

}  // namespace
}  // namespace mocap
