// The daemon over real ZeroMQ sockets on loopback (ports picked by the system, so tests can run
// in parallel). Assertions are on content, with generous timeouts, never on latency.
#include "service/daemon.h"

#include <gtest/gtest.h>

#include <set>
#include <zmq.hpp>

#include "ik/bvh.h"
#include "ik/fk.h"
#include "service/clients/cpp/client.h"
#include "service/clients/cpp/wire.h"
#include "service/clock.h"
#include "service/output/skeleton_wire.h"
#include "tests/service/daemon_fixture.h"
#include "tests/service/test_util.h"

namespace mocap {
namespace {

// Collects frames until `count` arrived or the timeout; returns them.
std::vector<pb::Frame> CollectFrames(Client& client, size_t count, double timeout_s = 20) {
  std::vector<pb::Frame> frames;
  test::WaitFor(
      [&] {
        while (auto event = client.Next(10)) {
          if (event->kind == ClientEvent::kFrame) frames.push_back(*event->frame);
          if (frames.size() >= count) return true;
        }
        return frames.size() >= count;
      },
      timeout_s);
  return frames;
}

TEST(Daemon, BvhClipArrivesInSequenceWithItsSkeleton) {
  const std::string clip = test::DataPath("bvh/walk_turn_left_90f.bvh");
  Config config = test::BvhConfig(clip);
  config.input.bvh.loop = false;
  config.input.bvh.speed = 3.0;
  Daemon daemon(config);
  daemon.Bind();
  Client client(test::ClientFor(daemon));
  // Let the subscription reach the server before the first frame (ZeroMQ's slow joiner).
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  daemon.Start();
  std::vector<pb::Frame> frames;
  auto drain = [&] {
    while (auto event = client.Next(10))
      if (event->kind == ClientEvent::kFrame) frames.push_back(*event->frame);
  };
  ASSERT_TRUE(test::WaitFor([&] {
    drain();
    return daemon.finished();
  }));
  const int64_t until = MonotonicNs() + 300 * kNsPerMs;  // the last frames still in flight
  while (MonotonicNs() < until && frames.size() < 90) drain();
  ASSERT_GE(frames.size(), 80u) << "most of the 90 frames arrive";
  EXPECT_EQ(client.counters().missed_frames, 0u);
  for (size_t i = 1; i < frames.size(); ++i)
    EXPECT_EQ(frames[i].sequence(), frames[i - 1].sequence() + 1);

  ASSERT_TRUE(client.synced());
  EXPECT_EQ(client.info().instance_id(), daemon.instance_id());
  EXPECT_EQ(client.info().protocol_version(), static_cast<uint32_t>(pb::PROTOCOL_VERSION_CURRENT));
  EXPECT_NEAR(client.info().frame_rate_hz(), 90.0, 0.01);  // the 30 fps clip at speed 3
  const pb::SkeletonDef* def = client.skeleton("actor");
  ASSERT_NE(def, nullptr);
  // What arrives is the clip: FK of the received pose = FK of the clip's frame, in metres.
  const Bvh bvh = ReadBvh(clip);
  const Skeleton wire_skeleton = SkeletonFromDef(*def, 1.0);
  LocalPose local;
  WorldPose received, expected;
  for (const pb::Frame& frame : frames) {
    ASSERT_EQ(frame.subjects_size(), 1);
    EXPECT_EQ(frame.instance_id(), daemon.instance_id());
    EXPECT_EQ(frame.subjects(0).tracking(), pb::TRACKING_OK);
    ASSERT_TRUE(LocalPoseFromWire(wire_skeleton, *def, frame.subjects(0), 1.0, &local));
    ForwardKinematics(wire_skeleton, local, &received);
    ASSERT_LT(frame.frame_number(), bvh.motion.num_frames);
    ForwardKinematics(bvh.skeleton, bvh.motion.frame(static_cast<int>(frame.frame_number())),
                      &expected);
    for (int j = 0; j < bvh.skeleton.num_joints(); ++j)
      ASSERT_LT((received.position[j] - 0.01 * expected.position[j]).norm(), 1e-6);
  }
}

// A skeleton file that writes a position channel on every joint, holding its offset, is the
// skeleton the bundled model was trained on.
TEST(Daemon, PositionChannelsThatRepeatTheOffsetsBindToTheModel) {
  Config config = test::SyntheticConfig(1.0);  // 30 fps, the model's rate
  config.skeleton.bvh = test::DataPath("bvh/wave_left_original_20f.bvh");
  config.filter.kind = "model";
  config.filter.lookahead = 4;
  Daemon daemon(config);
  EXPECT_EQ(daemon.skeleton().num_channels(), 72);
  EXPECT_EQ(daemon.skeleton().num_joints(), ReadBvh(config.skeleton.bvh).skeleton.num_joints());
}

TEST(Daemon, LateJoinerGetsTheSnapshot) {
  Config config = test::BvhConfig(test::DataPath("bvh/walk_turn_left_90f.bvh"));
  config.input.bvh.speed = 2.0;
  Daemon daemon(config);
  daemon.Start();
  Client early(test::ClientFor(daemon));
  ASSERT_GE(CollectFrames(early, 20).size(), 20u);
  Client late(test::ClientFor(daemon));
  bool synced = false;
  ASSERT_TRUE(test::WaitFor([&] {
    while (auto event = late.Next(10)) synced |= event->kind == ClientEvent::kSynced;
    return synced;
  }));
  EXPECT_EQ(late.info().instance_id(), daemon.instance_id());
  ASSERT_NE(late.skeleton("actor"), nullptr);
  EXPECT_GT(late.skeleton("actor")->joint_names_size(), 0);
  const uint64_t snapshot_sequence = late.last_frame().sequence();
  EXPECT_GT(snapshot_sequence, 0u);
  EXPECT_EQ(late.last_frame().subjects_size(), 1);  // the last frame itself, not just its number
  const std::vector<pb::Frame> after = CollectFrames(late, 5);
  ASSERT_EQ(after.size(), 5u);
  EXPECT_EQ(after[0].sequence(), snapshot_sequence + 1 + late.counters().missed_frames);
}

TEST(Daemon, SeveralPerformersReachTheClientAsSubjectsThatAppear) {
  Config config = test::SyntheticConfig(4.0);
  config.input.synthetic.clip = test::DataPath("bvh/walk_turn_left_90f.bvh");
  config.input.synthetic.distractor_clip = "";
  config.input.synthetic.performers = {{std::string(MOCAP_SOURCE_DIR) + "/data/clips/walk_normal.bvh", 0.9},
                                       {std::string(MOCAP_SOURCE_DIR) + "/data/clips/wave_both_hands.bvh", 1.0}};
  config.input.synthetic.ghost_rate = 0.02;
  config.tracking.max_subjects = 4;
  config.publish.info_interval_s = 0.2;
  Daemon daemon(config);
  daemon.Start();
  Client client(test::ClientFor(daemon));
  std::set<std::string> appeared, in_frames;
  size_t frames_with_three = 0;
  ASSERT_TRUE(test::WaitFor(
      [&] {
        while (auto event = client.Next(10)) {
          // Subjects that appeared before this client joined come with its snapshot.
          if (event->kind == ClientEvent::kSynced)
            for (const std::string& name : client.info().subjects()) appeared.insert(name);
          if (event->kind == ClientEvent::kSubject &&
              event->subject_event.kind() == pb::SubjectEvent::APPEARED) {
            appeared.insert(event->subject_event.subject());
            // Its definition is there before its first frame.
            EXPECT_NE(client.skeleton(event->subject_event.subject()), nullptr);
          }
          if (event->kind != ClientEvent::kFrame) continue;
          for (const pb::SubjectPose& pose : event->frame->subjects()) {
            in_frames.insert(pose.subject());
            EXPECT_NE(client.skeleton(pose.subject()), nullptr) << pose.subject();
          }
          frames_with_three += event->frame->subjects_size() == 3;
        }
        return frames_with_three >= 30;
      },
      30));
  // Three at first (announced, or in the snapshot); a clip that starts over sends its
  // performer back to its start (someone new as far as tracking goes), so more may come later.
  for (const char* name : {"subject_1", "subject_2", "subject_3"}) EXPECT_EQ(appeared.count(name), 1u);
  for (const std::string& name : in_frames) EXPECT_EQ(appeared.count(name), 1u) << name;
  // The info lists the subjects tracked now (none of them up front).
  EXPECT_TRUE(test::WaitFor([&] {
    while (client.Next(10)) {
    }
    return client.info().subjects_size() >= 3;
  }));
}

TEST(Daemon, SeveralPeoplesFramesGoOutWithoutWaitingForTheNextSet) {
  // Live, with two subject threads: a set's solves never wait for the next set (input faster
  // than live may run them beside its association: ReplaySource tests that). Frame k (every set
  // makes one: lookahead 0) is out before set k + 1 is in: the cameras have given 8 k views,
  // and no more before a third of a second (3 sets a second). Held for the next set, it would
  // come with 8 (k + 1) given.
  Config config = test::SyntheticConfig(0.1);
  config.input.synthetic.distractor_clip = "";
  config.input.synthetic.performers = {{std::string(MOCAP_SOURCE_DIR) + "/data/clips/walk_normal.bvh", 0.9},
                                       {std::string(MOCAP_SOURCE_DIR) + "/data/clips/wave_both_hands.bvh", 1.0}};
  config.tracking.max_subjects = 3;
  config.pipeline.subject_threads = 2;
  config.filter.kind = "none";
  config.filter.lookahead = 0;
  Daemon daemon(config);
  daemon.Start();
  Client client(test::ClientFor(daemon));
  EXPECT_TRUE(test::FramesGoOutBeforeTheNextSet(client, 8, 2, 4));
}

TEST(Daemon, StalledSubscriberDoesNotDelayAnother) {
  Config config = test::BvhConfig(test::DataPath("bvh/walk_turn_left_90f.bvh"));
  config.input.bvh.speed = 4.0;  // 120 frames/s
  Daemon daemon(config);
  daemon.Bind();
  zmq::context_t context(1);
  zmq::socket_t stalled(context, zmq::socket_type::sub);
  stalled.set(zmq::sockopt::rcvhwm, 1);
  stalled.set(zmq::sockopt::rcvbuf, 4096);
  stalled.set(zmq::sockopt::subscribe, wire::Subscription(wire::kTopicFrame));
  stalled.connect(daemon.data_endpoint());
  Client active(test::ClientFor(daemon));
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  daemon.Start();
  const std::vector<pb::Frame> frames = CollectFrames(active, 360);  // 3 s of frames
  daemon.Stop();
  ASSERT_EQ(frames.size(), 360u);
  const uint64_t published = daemon.stats().frames_out.load();
  // The active subscriber saw (nearly) everything; missing frames would mean the stalled one held
  // the publisher back.
  EXPECT_LE(active.counters().missed_frames, published / 20);
  EXPECT_EQ(daemon.stats().output_queue_drops.load(), 0u);
  // The stalled one, read only now, got a bounded backlog, not the whole stream.
  size_t backlog = 0;
  zmq::message_t message;
  while (stalled.recv(message, zmq::recv_flags::dontwait)) ++backlog;
  EXPECT_LT(backlog, published / 2) << "published " << published;
}

TEST(Daemon, RestartIsNoticedByTheClient) {
  Config config = test::BvhConfig(test::DataPath("bvh/walk_turn_left_90f.bvh"));
  config.input.bvh.speed = 2.0;
  auto first = std::make_unique<Daemon>(config);
  first->Start();
  const uint64_t first_id = first->instance_id();
  ClientOptions options = test::ClientFor(*first);
  options.silence_timeout_ms = 60000;  // the instance id, not silence, must reveal the restart
  Client client(options);
  ASSERT_GE(CollectFrames(client, 10).size(), 10u);
  EXPECT_EQ(client.info().instance_id(), first_id);

  // A new daemon on the same endpoints.
  config.publish.data_endpoint = first->data_endpoint();
  config.publish.control_endpoint = first->control_endpoint();
  first->Stop();
  first.reset();
  Daemon second(config);
  ASSERT_TRUE(test::StartWhenFree(second));
  bool restarted = false, resynced = false;
  std::vector<pb::Frame> frames;
  ASSERT_TRUE(test::WaitFor([&] {
    while (auto event = client.Next(10)) {
      restarted |= event->kind == ClientEvent::kRestart;
      resynced |= restarted && event->kind == ClientEvent::kSynced;
      if (resynced && event->kind == ClientEvent::kFrame) frames.push_back(*event->frame);
    }
    return frames.size() >= 5;
  })) << "restarted "
      << restarted << " resynced " << resynced;
  EXPECT_NE(second.instance_id(), first_id);
  EXPECT_EQ(client.info().instance_id(), second.instance_id());
  EXPECT_EQ(client.counters().restarts, 1u);
  for (const pb::Frame& f : frames) EXPECT_EQ(f.instance_id(), second.instance_id());
  ASSERT_NE(client.skeleton("actor"), nullptr);
}

TEST(Daemon, ControlSocketAnswersAndSurvivesGarbage) {
  Config config = test::BvhConfig(test::DataPath("bvh/walk_turn_left_90f.bvh"));
  Daemon daemon(config);
  daemon.Start();
  zmq::context_t context(1);
  // A DEALER sending garbage gets an error reply, not silence, and the server lives on.
  zmq::socket_t dealer(context, zmq::socket_type::dealer);
  dealer.set(zmq::sockopt::rcvtimeo, 10000);
  dealer.connect(daemon.control_endpoint());
  dealer.send(zmq::str_buffer("\xff\xff\xff not a protobuf"), zmq::send_flags::none);
  zmq::message_t reply_bytes;
  ASSERT_TRUE(dealer.recv(reply_bytes));
  pb::ControlReply reply;
  ASSERT_TRUE(reply.ParseFromArray(reply_bytes.data(), static_cast<int>(reply_bytes.size())));
  EXPECT_FALSE(reply.ok());
  EXPECT_FALSE(reply.error().empty());
  // An empty request: no command.
  dealer.send(zmq::message_t(), zmq::send_flags::none);
  ASSERT_TRUE(dealer.recv(reply_bytes));
  ASSERT_TRUE(reply.ParseFromArray(reply_bytes.data(), static_cast<int>(reply_bytes.size())));
  EXPECT_FALSE(reply.ok());
  // A REQ socket (its envelope has an empty delimiter frame) works too.
  zmq::socket_t req(context, zmq::socket_type::req);
  req.set(zmq::sockopt::rcvtimeo, 10000);
  req.connect(daemon.control_endpoint());
  pb::ControlRequest request;
  request.set_request_id(77);
  request.mutable_time_sync()->set_client_send_time_ns(123);
  req.send(zmq::buffer(request.SerializeAsString()), zmq::send_flags::none);
  ASSERT_TRUE(req.recv(reply_bytes));
  ASSERT_TRUE(reply.ParseFromArray(reply_bytes.data(), static_cast<int>(reply_bytes.size())));
  EXPECT_TRUE(reply.ok());
  EXPECT_EQ(reply.request_id(), 77u);
  EXPECT_EQ(reply.time_sync().client_send_time_ns(), 123);
  EXPECT_GE(reply.time_sync().server_send_time_ns(), reply.time_sync().server_receive_time_ns());
  // Status through the client library.
  Client client(test::ClientFor(daemon));
  ASSERT_GE(CollectFrames(client, 3).size(), 3u);
  const auto status = client.Status(5000);
  ASSERT_TRUE(status.has_value());
  EXPECT_EQ(status->info().instance_id(), daemon.instance_id());
  EXPECT_GT(status->last_sequence(), 0u);
  EXPECT_TRUE(client.SyncClock(3, 5000));
  EXPECT_LT(std::abs(client.clock_offset_ns()), 1000000000);  // same host: the same clock
}

TEST(Daemon, SilenceMakesTheClientReconnectAndResync) {
  Config config = test::BvhConfig(test::DataPath("bvh/walk_turn_left_90f.bvh"));
  auto first = std::make_unique<Daemon>(config);
  first->Start();
  ClientOptions options = test::ClientFor(*first);
  options.silence_timeout_ms = 500;
  Client client(options);
  ASSERT_GE(CollectFrames(client, 5).size(), 5u);
  config.publish.data_endpoint = first->data_endpoint();
  config.publish.control_endpoint = first->control_endpoint();
  first->Stop();
  first.reset();
  // Nothing at all for longer than the silence timeout: the client notices and reconnects.
  bool silent = false;
  ASSERT_TRUE(test::WaitFor([&] {
    while (auto e = client.Next(10)) silent |= e->kind == ClientEvent::kSilent;
    return silent;
  }));
  EXPECT_FALSE(client.synced());
  EXPECT_GE(client.counters().reconnects, 1u);
  Daemon second(config);
  ASSERT_TRUE(test::StartWhenFree(second));
  std::vector<pb::Frame> frames;
  ASSERT_TRUE(test::WaitFor([&] {
    while (auto e = client.Next(10))
      if (e->kind == ClientEvent::kFrame) frames.push_back(*e->frame);
    return frames.size() >= 3;
  }));
  EXPECT_TRUE(client.synced());
  EXPECT_EQ(client.info().instance_id(), second.instance_id());
  for (const pb::Frame& f : frames) EXPECT_EQ(f.instance_id(), second.instance_id());
}

TEST(Daemon, HeartbeatsFlowWhileNoFramesDo) {
  Config config = test::BvhConfig(test::DataPath("bvh/walk_turn_left_90f.bvh"));
  config.input.bvh.loop = false;
  config.input.bvh.speed = 10;
  Daemon daemon(config);
  daemon.Start();
  ASSERT_TRUE(daemon.WaitFinished(20000));  // the clip is over: no more frames
  zmq::context_t context(1);
  zmq::socket_t sub(context, zmq::socket_type::sub);
  sub.set(zmq::sockopt::subscribe, wire::Subscription(wire::kTopicHeartbeat));
  sub.set(zmq::sockopt::rcvtimeo, 10000);
  sub.connect(daemon.data_endpoint());
  zmq::message_t message;
  for (int i = 0; i < 2; ++i) {
    ASSERT_TRUE(sub.recv(message));
    const auto view = wire::SplitMessage(message.data(), message.size());
    ASSERT_TRUE(view.has_value());
    EXPECT_EQ(view->topic, "heartbeat");
    pb::Heartbeat heartbeat;
    ASSERT_TRUE(
        heartbeat.ParseFromArray(view->payload.data(), static_cast<int>(view->payload.size())));
    EXPECT_EQ(heartbeat.instance_id(), daemon.instance_id());
    EXPECT_EQ(heartbeat.last_sequence(), daemon.stats().frames_out.load());
  }
}

}  // namespace
}  // namespace mocap
