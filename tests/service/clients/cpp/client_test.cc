// The client library against a scripted server (XPUB + ROUTER in the test), so every gap,
// stale frame and restart is exactly the one the test sends.
#include "service/clients/cpp/client.h"

#include <gtest/gtest.h>
#include <pthread.h>

#include <atomic>
#include <csignal>
#include <thread>
#include <zmq.hpp>

#include "service/clients/cpp/wire.h"
#include "tests/service/output/subject_frames.h"
#include "tests/service/test_util.h"

namespace mocap {
namespace {

class FakeServer {
 public:
  explicit FakeServer(uint64_t instance_id)
      : instance_id_(instance_id),
        pub_(context_, zmq::socket_type::xpub),
        router_(context_, zmq::socket_type::router) {
    pub_.set(zmq::sockopt::linger, 0);
    router_.set(zmq::sockopt::linger, 0);
    pub_.bind("tcp://127.0.0.1:*");
    router_.bind("tcp://127.0.0.1:*");
  }
  void set_instance(uint64_t id) { instance_id_ = id; }
  std::string data_endpoint() { return pub_.get(zmq::sockopt::last_endpoint); }
  std::string control_endpoint() { return router_.get(zmq::sockopt::last_endpoint); }

  // Waits for the client's subscription (XPUB shows it as a message).
  bool WaitSubscriber() {
    pub_.set(zmq::sockopt::rcvtimeo, 10000);
    zmq::message_t m;
    return static_cast<bool>(pub_.recv(m));
  }
  // Answers one snapshot request with `sequence` (0: no last frame), running `client` meanwhile
  // (it asks once its subscription is live).
  bool AnswerSnapshot(Client& client, uint64_t sequence, double timeout_s = 10) {
    zmq::message_t identity, payload;
    const bool got = test::WaitFor(
        [&] {
          client.Next(2);
          if (!router_.recv(identity, zmq::recv_flags::dontwait)) return false;
          return static_cast<bool>(router_.recv(payload));
        },
        timeout_s);
    if (!got) return false;
    pb::ControlRequest request;
    if (!request.ParseFromArray(payload.data(), static_cast<int>(payload.size()))) return false;
    pb::ControlReply reply;
    reply.set_request_id(request.request_id());
    reply.set_ok(true);
    pb::Snapshot* snapshot = reply.mutable_snapshot();
    snapshot->mutable_info()->set_instance_id(instance_id_);
    snapshot->mutable_info()->set_frame_rate_hz(30);
    snapshot->add_skeletons()->set_subject("actor");
    if (sequence > 0) *snapshot->mutable_last_frame() = MakeFrame(sequence);
    snapshot->set_sequence(sequence);
    router_.send(identity, zmq::send_flags::sndmore);
    router_.send(zmq::buffer(reply.SerializeAsString()), zmq::send_flags::none);
    return true;
  }
  pb::Frame MakeFrame(uint64_t sequence, uint64_t instance = 0) const {
    pb::Frame f;
    f.set_sequence(sequence);
    f.set_frame_number(static_cast<int64_t>(sequence) + 1000);
    f.set_instance_id(instance ? instance : instance_id_);
    f.add_subjects()->set_subject("actor");
    return f;
  }
  void SendFrame(uint64_t sequence, uint64_t instance = 0) {
    pub_.send(zmq::buffer(wire::EncodeMessage(wire::kTopicFrame, MakeFrame(sequence, instance))),
              zmq::send_flags::none);
  }
  void SendRaw(const std::string& bytes) { pub_.send(zmq::buffer(bytes), zmq::send_flags::none); }
  void SendInfo(const std::vector<std::string>& subjects) {
    pb::ServerInfo info;
    info.set_instance_id(instance_id_);
    for (const std::string& s : subjects) info.add_subjects(s);
    pub_.send(zmq::buffer(wire::EncodeMessage(wire::kTopicInfo, info)), zmq::send_flags::none);
  }
  void SendSubjectEvent(const std::string& subject, pb::SubjectEvent::Kind kind) {
    pb::SubjectEvent event;
    event.set_instance_id(instance_id_);
    event.set_subject(subject);
    event.set_kind(kind);
    pub_.send(zmq::buffer(wire::EncodeMessage(wire::kTopicSubject, event)), zmq::send_flags::none);
  }
  void SendHeartbeat(uint64_t instance) {
    pb::Heartbeat h;
    h.set_instance_id(instance);
    pub_.send(zmq::buffer(wire::EncodeMessage(wire::kTopicHeartbeat, h)), zmq::send_flags::none);
  }

 private:
  uint64_t instance_id_;
  zmq::context_t context_{1};
  zmq::socket_t pub_, router_;
};

ClientOptions OptionsFor(FakeServer& server) {
  ClientOptions options;
  options.data_endpoint = server.data_endpoint();
  options.control_endpoint = server.control_endpoint();
  options.silence_timeout_ms = 60000;
  options.request_timeout_ms = 60000;
  return options;
}

// Drains events for up to timeout_s or until `frames` frames came.
std::vector<ClientEvent> Drain(Client& client, size_t frames, std::vector<pb::Frame>* out,
                               double timeout_s = 10) {
  std::vector<ClientEvent> events;
  test::WaitFor(
      [&] {
        while (auto e = client.Next(5)) {
          if (e->kind == ClientEvent::kFrame) out->push_back(*e->frame);
          events.push_back(*e);
        }
        return out->size() >= frames;
      },
      timeout_s);
  return events;
}

TEST(Client, HeldFramesFollowTheSnapshotAndGapsAreCounted) {
  FakeServer server(111);
  Client client(OptionsFor(server));
  ASSERT_TRUE(server.WaitSubscriber());
  // Frames that arrive before the snapshot are held; those the snapshot covers are dropped.
  server.SendFrame(9);
  server.SendFrame(10);
  server.SendFrame(11);
  ASSERT_TRUE(server.AnswerSnapshot(client, 10));
  server.SendFrame(12);
  server.SendFrame(15);  // 13 and 14 lost
  server.SendFrame(14);  // late: older than the last delivered
  server.SendFrame(16);
  std::vector<pb::Frame> frames;
  const auto events = Drain(client, 4, &frames);
  ASSERT_EQ(frames.size(), 4u);
  EXPECT_EQ(frames[0].sequence(), 11u);
  EXPECT_EQ(frames[1].sequence(), 12u);
  EXPECT_EQ(frames[2].sequence(), 15u);
  EXPECT_EQ(frames[3].sequence(), 16u);
  ASSERT_FALSE(events.empty());
  EXPECT_EQ(events[0].kind, ClientEvent::kSynced);
  uint64_t missed_before_15 = 0;
  for (const ClientEvent& e : events)
    if (e.kind == ClientEvent::kFrame && e.frame == nullptr)
      FAIL() << "frame event without a frame";
  for (size_t i = 0, f = 0; i < events.size(); ++i)
    if (events[i].kind == ClientEvent::kFrame && frames[f++].sequence() == 15)
      missed_before_15 = events[i].missed_before;
  EXPECT_EQ(missed_before_15, 2u);
  EXPECT_EQ(client.counters().gaps, 1u);
  EXPECT_EQ(client.counters().missed_frames, 2u);
  EXPECT_EQ(client.counters().stale_frames, 3u);  // 9, 10 (covered by the snapshot) and 14
  EXPECT_EQ(client.info().instance_id(), 111u);
  EXPECT_NE(client.skeleton("actor"), nullptr);
}

void IgnoreSignal(int) {}

// A Ctrl-C handler's signal interrupts zmq_poll with EINTR: Next returns empty (the caller then
// sees its flag) instead of throwing, as `mocap record-bvh` needs to write its file at Ctrl-C.
TEST(Client, SignalDuringTheWaitReturnsEmpty) {
  FakeServer server(111);
  Client client(OptionsFor(server));
  struct sigaction action = {}, previous = {};
  action.sa_handler = IgnoreSignal;
  ASSERT_EQ(sigaction(SIGUSR1, &action, &previous), 0);
  const pthread_t waiter = pthread_self();
  std::atomic<bool> done{false};
  std::thread signaller([&] {
    while (!done) {
      pthread_kill(waiter, SIGUSR1);
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
  });
  std::optional<ClientEvent> event;
  EXPECT_NO_THROW(event = client.Next(10000));
  done = true;
  signaller.join();
  sigaction(SIGUSR1, &previous, nullptr);
  EXPECT_FALSE(event.has_value());
}

TEST(Client, MalformedMessagesAreCountedNotFatal) {
  FakeServer server(5);
  Client client(OptionsFor(server));
  ASSERT_TRUE(server.WaitSubscriber());
  ASSERT_TRUE(server.AnswerSnapshot(client, 0));
  server.SendRaw("no terminator at all");
  server.SendRaw(std::string("frame\0", 6) + "\x0a\xff\xff\xff\xff garbage");
  server.SendRaw(std::string("heartbeat\0", 10) + "\xff");
  server.SendRaw(std::string("some/new/topic\0", 15) + "whatever");  // unknown topics: ignored
  server.SendFrame(1);
  std::vector<pb::Frame> frames;
  Drain(client, 1, &frames);
  ASSERT_EQ(frames.size(), 1u);
  EXPECT_EQ(frames[0].sequence(), 1u);
  EXPECT_EQ(client.counters().malformed, 3u);
}

TEST(Client, NewInstanceIdMeansRestartAndResync) {
  FakeServer server(1);
  Client client(OptionsFor(server));
  ASSERT_TRUE(server.WaitSubscriber());
  ASSERT_TRUE(server.AnswerSnapshot(client, 0));
  server.SendFrame(1);
  server.SendFrame(2);
  std::vector<pb::Frame> frames;
  Drain(client, 2, &frames);
  ASSERT_EQ(frames.size(), 2u);
  // Same endpoints, another daemon: its heartbeat carries a new instance id.
  server.SendHeartbeat(2);
  bool restart = false;
  ASSERT_TRUE(test::WaitFor([&] {
    while (auto e = client.Next(5)) restart |= e->kind == ClientEvent::kRestart;
    return restart;
  }));
  EXPECT_FALSE(client.synced());
  EXPECT_EQ(client.counters().restarts, 1u);
  // The client asked for a new snapshot: answer as the new instance, whose sequence starts over.
  server.set_instance(2);
  ASSERT_TRUE(server.AnswerSnapshot(client, 0));
  server.SendFrame(3, 1);  // a straggler of the old instance: stale, not another restart
  server.SendFrame(1, 2);
  server.SendFrame(2, 2);
  frames.clear();
  Drain(client, 2, &frames);
  ASSERT_EQ(frames.size(), 2u);
  EXPECT_EQ(frames[0].instance_id(), 2u);
  EXPECT_EQ(frames[0].sequence(), 1u);
  EXPECT_EQ(frames[1].sequence(), 2u);
  EXPECT_TRUE(client.synced());
  EXPECT_EQ(client.info().instance_id(), 2u);
  EXPECT_EQ(client.counters().restarts, 1u);
  EXPECT_EQ(client.counters().stale_frames, 1u);
}

std::string Summary(const ClientEvent& e) {
  switch (e.kind) {
    case ClientEvent::kSkeleton:
      return "skeleton " + e.subject;
    case ClientEvent::kSubject:
      return pb::SubjectEvent::Kind_Name(e.subject_event.kind()) + " " + e.subject;
    case ClientEvent::kFrame: {
      std::string text = "frame";
      for (const pb::SubjectPose& p : e.frame->subjects()) text += " " + p.subject();
      return text;
    }
    case ClientEvent::kSynced:
      return "synced";
    default:
      return "other";
  }
}

// Against the real publisher: subjects that come and go after the snapshot arrive as kSkeleton,
// kSubject APPEARED, frames, kSubject LOST, in that order, and skeletons() follows them.
TEST(Client, SubjectsThatComeAndGoFollowTheContractsOrder) {
  test::TestPublisher server(0x5151);
  server.publisher().SetInfo(server.info());
  server.publisher().Start();
  const uint64_t id = server.instance_id();
  auto first = test::OutputFrameWith(1, id, {"subject_1"});
  first->skeletons.push_back(test::SubjectDef("subject_1"));
  first->events.push_back(test::SubjectEventOf("subject_1", pb::SubjectEvent::APPEARED, 1001));
  server.Push(std::move(first));

  ClientOptions options;
  options.data_endpoint = server.publisher().data_endpoint();
  options.control_endpoint = server.publisher().control_endpoint();
  Client client(options);
  // Frames with subject_1 until the client is synced and receives them.
  uint64_t sequence = 2;
  bool live = false;
  ASSERT_TRUE(test::WaitFor(
      [&] {
        server.Push(test::OutputFrameWith(sequence++, id, {"subject_1"}));
        while (auto e = client.Next(10))
          live = live || (client.synced() && e->kind == ClientEvent::kFrame);
        return live;
      },
      20));
  ASSERT_NE(client.skeleton("subject_1"), nullptr);
  EXPECT_EQ(client.skeletons().size(), 1u);

  auto appear = test::OutputFrameWith(sequence++, id, {"subject_1", "subject_2"});
  appear->skeletons.push_back(test::SubjectDef("subject_2"));
  appear->events.push_back(test::SubjectEventOf("subject_2", pb::SubjectEvent::APPEARED, 1));
  server.Push(std::move(appear));
  auto lose = test::OutputFrameWith(sequence++, id, {"subject_2"});
  lose->events.push_back(test::SubjectEventOf("subject_1", pb::SubjectEvent::LOST, 1));
  server.Push(std::move(lose));
  const uint64_t last = sequence - 1;

  std::vector<std::string> got;
  bool have_2_at_appeared = false, have_1_at_lost = true;
  ASSERT_TRUE(test::WaitFor(
      [&] {
        while (auto e = client.Next(10)) {
          if (e->kind == ClientEvent::kFrame && e->frame->sequence() < last - 1) continue;
          if (e->kind == ClientEvent::kHeartbeat) continue;
          got.push_back(Summary(*e));
          if (e->kind == ClientEvent::kSubject && e->subject == "subject_2")
            have_2_at_appeared = client.skeleton("subject_2") != nullptr;
          if (e->kind == ClientEvent::kSubject && e->subject == "subject_1")
            have_1_at_lost = client.skeleton("subject_1") != nullptr;
          if (e->kind == ClientEvent::kFrame && e->frame->sequence() == last) return true;
        }
        return false;
      },
      20));
  EXPECT_EQ(got, (std::vector<std::string>{"skeleton subject_2", "APPEARED subject_2",
                                           "frame subject_1 subject_2", "LOST subject_1",
                                           "frame subject_2"}));
  EXPECT_TRUE(have_2_at_appeared);
  EXPECT_FALSE(have_1_at_lost);
  ASSERT_EQ(client.skeletons().size(), 1u);
  EXPECT_EQ(client.skeletons().begin()->first, "subject_2");
  EXPECT_EQ(client.counters().subject_events, 2u);
  EXPECT_EQ(client.info().subjects_size(), 1);
}

// A subject event before the snapshot is the snapshot's business; after it, a LOST drops the
// definition, and an info that no longer lists a subject drops it too (a LOST that was missed).
TEST(Client, SubjectEventsBeforeTheSnapshotAreIgnoredAndInfoIsAuthoritative) {
  FakeServer server(222);
  Client client(OptionsFor(server));
  ASSERT_TRUE(server.WaitSubscriber());
  server.SendSubjectEvent("actor", pb::SubjectEvent::LOST);  // before the snapshot
  ASSERT_TRUE(server.AnswerSnapshot(client, 5));
  server.SendFrame(6);
  std::vector<pb::Frame> frames;
  auto events = Drain(client, 1, &frames);
  ASSERT_EQ(frames.size(), 1u);
  for (const ClientEvent& e : events) EXPECT_NE(e.kind, ClientEvent::kSubject);
  ASSERT_NE(client.skeleton("actor"), nullptr);

  server.SendInfo({"actor"});  // still listed: kept
  server.SendFrame(7);
  frames.clear();
  Drain(client, 1, &frames);
  ASSERT_NE(client.skeleton("actor"), nullptr);
  server.SendInfo({});
  server.SendFrame(8);
  frames.clear();
  Drain(client, 1, &frames);
  EXPECT_EQ(client.skeleton("actor"), nullptr);
  EXPECT_EQ(client.counters().subject_events, 0u);
}

}  // namespace
}  // namespace mocap
