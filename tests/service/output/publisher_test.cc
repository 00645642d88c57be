// The publisher on loopback sockets, driven with OutputFrames: what a subscriber (SUB) and a
// late joiner (snapshot on the control socket) see as subjects come and go.
#include "service/output/publisher.h"

#include <gtest/gtest.h>

#include <chrono>
#include <optional>
#include <string>
#include <vector>
#include <zmq.hpp>

#include "service/clients/cpp/wire.h"
#include "tests/service/output/subject_frames.h"
#include "tests/service/test_util.h"

namespace mocap {
namespace {

using test::OutputFrameWith;
using test::SubjectDef;
using test::SubjectEventOf;
using test::TestPublisher;

struct Message {
  std::string topic;
  std::string payload;
};

class Subscriber {
 public:
  Subscriber(zmq::context_t& context, const std::string& endpoint)
      : sub_(context, zmq::socket_type::sub) {
    sub_.set(zmq::sockopt::linger, 0);
    sub_.set(zmq::sockopt::rcvhwm, 10000);
    sub_.set(zmq::sockopt::subscribe, "");
    sub_.connect(endpoint);
  }
  std::optional<Message> Receive(int timeout_ms = 5000) {
    sub_.set(zmq::sockopt::rcvtimeo, timeout_ms);
    zmq::message_t m;
    if (!sub_.recv(m)) return std::nullopt;
    const auto view = wire::SplitMessage(m.data(), m.size());
    if (!view) return Message{"(malformed)", ""};
    return Message{std::string(view->topic), std::string(view->payload)};
  }
  // Every message but heartbeats up to and including the Frame numbered `sequence`.
  std::vector<Message> ReceiveThrough(uint64_t sequence) {
    std::vector<Message> out;
    while (auto m = Receive()) {
      if (m->topic == wire::kTopicHeartbeat) continue;
      out.push_back(*m);
      pb::Frame frame;
      if (m->topic == wire::kTopicFrame && frame.ParseFromString(m->payload) &&
          frame.sequence() >= sequence)
        break;
    }
    return out;
  }

 private:
  zmq::socket_t sub_;
};

// Frames without subjects until the subscriber sees something (its subscription is live), then
// everything up to one more of them is dropped; returns the next sequence to use.
uint64_t WarmUp(TestPublisher& server, Subscriber& sub) {
  uint64_t sequence = 1;
  while (sequence < 1000) {
    server.Push(OutputFrameWith(sequence++, server.instance_id(), {}));
    if (sub.Receive(20)) break;
  }
  EXPECT_LT(sequence, 1000u) << "the subscription never came up";
  server.Push(OutputFrameWith(sequence, server.instance_id(), {}));
  sub.ReceiveThrough(sequence);
  return sequence + 1;
}

pb::Snapshot TakeSnapshot(TestPublisher& server) {
  zmq::socket_t dealer(server.context(), zmq::socket_type::dealer);
  dealer.set(zmq::sockopt::linger, 0);
  dealer.set(zmq::sockopt::rcvtimeo, 5000);
  dealer.connect(server.publisher().control_endpoint());
  pb::ControlRequest request;
  request.set_request_id(1);
  request.mutable_snapshot();
  dealer.send(zmq::buffer(request.SerializeAsString()), zmq::send_flags::none);
  zmq::message_t m;
  pb::ControlReply reply;
  EXPECT_TRUE(dealer.recv(m)) << "no snapshot";
  EXPECT_TRUE(reply.ParseFromArray(m.data(), static_cast<int>(m.size())));
  return reply.snapshot();
}

pb::Status TakeStatus(TestPublisher& server) {
  zmq::socket_t dealer(server.context(), zmq::socket_type::dealer);
  dealer.set(zmq::sockopt::linger, 0);
  dealer.set(zmq::sockopt::rcvtimeo, 5000);
  dealer.connect(server.publisher().control_endpoint());
  pb::ControlRequest request;
  request.set_request_id(2);
  request.mutable_status();
  dealer.send(zmq::buffer(request.SerializeAsString()), zmq::send_flags::none);
  zmq::message_t m;
  pb::ControlReply reply;
  EXPECT_TRUE(dealer.recv(m)) << "no status";
  EXPECT_TRUE(reply.ParseFromArray(m.data(), static_cast<int>(m.size())));
  return reply.status();
}

std::vector<std::string> Names(const google::protobuf::RepeatedPtrField<std::string>& names) {
  return {names.begin(), names.end()};
}

std::vector<std::string> SkeletonSubjects(const pb::Snapshot& snapshot) {
  std::vector<std::string> out;
  for (const pb::SkeletonDef& def : snapshot.skeletons()) out.push_back(def.subject());
  return out;
}

// "skeleton/s", "APPEARED s" / "LOST s" (the event's frame number after '@'), "info a,b",
// "frame N: a,b".
std::string Describe(const Message& m) {
  if (m.topic == wire::kTopicSubject) {
    pb::SubjectEvent e;
    e.ParseFromString(m.payload);
    return pb::SubjectEvent::Kind_Name(e.kind()) + " " + e.subject() + "@" +
           std::to_string(e.frame_number());
  }
  if (m.topic == wire::kTopicInfo) {
    pb::ServerInfo info;
    info.ParseFromString(m.payload);
    std::string text = "info";
    for (int i = 0; i < info.subjects_size(); ++i) text += (i ? "," : " ") + info.subjects(i);
    return text;
  }
  if (m.topic == wire::kTopicFrame) {
    pb::Frame f;
    f.ParseFromString(m.payload);
    std::string text = "frame " + std::to_string(f.sequence()) + ":";
    for (int i = 0; i < f.subjects_size(); ++i) text += (i ? "," : " ") + f.subjects(i).subject();
    return text;
  }
  return m.topic;
}

std::vector<std::string> Describe(const std::vector<Message>& messages) {
  std::vector<std::string> out;
  for (const Message& m : messages) out.push_back(Describe(m));
  return out;
}

TEST(Publisher, SubjectChangesGoOutBeforeTheirFrameInTheContractsOrder) {
  TestPublisher server(0xabc);
  pb::ServerInfo info = server.info();
  info.add_subjects("not_from_set_info");  // ServerInfo.subjects follows the definitions only
  server.publisher().SetInfo(info);
  server.publisher().Start();
  Subscriber sub(server.context(), server.publisher().data_endpoint());
  const uint64_t s = WarmUp(server, sub);
  const int64_t n = static_cast<int64_t>(s) + 1000;  // frame_number of frame s

  auto a = OutputFrameWith(s, server.instance_id(), {"subject_1"});
  a->skeletons.push_back(SubjectDef("subject_1"));
  a->events.push_back(SubjectEventOf("subject_1", pb::SubjectEvent::APPEARED, n));
  server.Push(std::move(a));
  server.Push(OutputFrameWith(s + 1, server.instance_id(), {"subject_1"}));
  auto b = OutputFrameWith(s + 2, server.instance_id(), {"subject_1", "subject_2"});
  b->skeletons.push_back(SubjectDef("subject_2"));
  b->events.push_back(SubjectEventOf("subject_2", pb::SubjectEvent::APPEARED, n + 2));
  server.Push(std::move(b));
  auto c = OutputFrameWith(s + 3, server.instance_id(), {"subject_2"});
  c->events.push_back(SubjectEventOf("subject_1", pb::SubjectEvent::LOST, n + 2));
  server.Push(std::move(c));
  auto d = OutputFrameWith(s + 4, server.instance_id(), {});
  d->events.push_back(SubjectEventOf("subject_2", pb::SubjectEvent::LOST, n + 3));
  server.Push(std::move(d));

  const std::vector<Message> got = sub.ReceiveThrough(s + 4);
  const auto N = [&](int64_t k) { return std::to_string(n + k); };
  const auto F = [&](uint64_t k) { return "frame " + std::to_string(s + k) + ":"; };
  const std::vector<std::string> want = {"skeleton/subject_1",
                                         "APPEARED subject_1@" + N(0),
                                         "info subject_1",
                                         F(0) + " subject_1",
                                         F(1) + " subject_1",
                                         "skeleton/subject_2",
                                         "APPEARED subject_2@" + N(2),
                                         "info subject_1,subject_2",
                                         F(2) + " subject_1,subject_2",
                                         "LOST subject_1@" + N(2),
                                         "info subject_2",
                                         F(3) + " subject_2",
                                         "LOST subject_2@" + N(3),
                                         "info",
                                         F(4)};
  EXPECT_EQ(Describe(got), want);
  // Events without an instance id carry the server's.
  for (const Message& m : got) {
    if (m.topic != wire::kTopicSubject) continue;
    pb::SubjectEvent e;
    ASSERT_TRUE(e.ParseFromString(m.payload));
    EXPECT_EQ(e.instance_id(), server.instance_id());
  }
}

TEST(Publisher, SnapshotAndStatusHoldTheSubjectsTrackedNow) {
  TestPublisher server(0xabd);
  server.publisher().SetInfo(server.info());
  server.publisher().Start();
  Subscriber sub(server.context(), server.publisher().data_endpoint());
  const uint64_t s = WarmUp(server, sub);

  pb::Snapshot snap = TakeSnapshot(server);
  EXPECT_TRUE(snap.skeletons().empty());
  EXPECT_TRUE(snap.info().subjects().empty());

  auto a = OutputFrameWith(s, server.instance_id(), {"subject_1", "subject_2"});
  a->skeletons.push_back(SubjectDef("subject_1"));
  a->skeletons.push_back(SubjectDef("subject_2"));
  a->events.push_back(SubjectEventOf("subject_1", pb::SubjectEvent::APPEARED, 1));
  a->events.push_back(SubjectEventOf("subject_2", pb::SubjectEvent::APPEARED, 1));
  server.Push(std::move(a));
  sub.ReceiveThrough(s);
  snap = TakeSnapshot(server);
  EXPECT_EQ(SkeletonSubjects(snap), (std::vector<std::string>{"subject_1", "subject_2"}));
  EXPECT_EQ(Names(snap.info().subjects()), (std::vector<std::string>{"subject_1", "subject_2"}));
  EXPECT_EQ(snap.sequence(), s);
  EXPECT_EQ(snap.last_frame().subjects_size(), 2);

  auto b = OutputFrameWith(s + 1, server.instance_id(), {"subject_2"});
  b->events.push_back(SubjectEventOf("subject_1", pb::SubjectEvent::LOST, 1));
  server.Push(std::move(b));
  sub.ReceiveThrough(s + 1);
  snap = TakeSnapshot(server);
  EXPECT_EQ(SkeletonSubjects(snap), (std::vector<std::string>{"subject_2"}));
  EXPECT_EQ(Names(snap.info().subjects()), (std::vector<std::string>{"subject_2"}));
  // The daemon's status says what its ServerInfo says; the publisher's set wins for subjects.
  EXPECT_EQ(Names(TakeStatus(server).info().subjects()), (std::vector<std::string>{"subject_2"}));

  // A returning person under its old name, with a new definition: the new one replaces it.
  auto c = OutputFrameWith(s + 2, server.instance_id(), {"subject_2", "subject_1"});
  c->skeletons.push_back(SubjectDef("subject_1", 2, 0.4));
  c->events.push_back(SubjectEventOf("subject_1", pb::SubjectEvent::APPEARED, 3));
  server.Push(std::move(c));
  sub.ReceiveThrough(s + 2);
  snap = TakeSnapshot(server);
  ASSERT_EQ(SkeletonSubjects(snap), (std::vector<std::string>{"subject_2", "subject_1"}));
  EXPECT_EQ(snap.skeletons(1).revision(), 2u);
  EXPECT_DOUBLE_EQ(snap.skeletons(1).rest_offsets_m(2).y(), 0.4);

  // A changed definition without an event (bones refitted) replaces it too; info stays.
  auto d = OutputFrameWith(s + 3, server.instance_id(), {"subject_2", "subject_1"});
  d->skeletons.push_back(SubjectDef("subject_2", 2, 0.35));
  server.Push(std::move(d));
  const std::vector<Message> got = sub.ReceiveThrough(s + 3);
  EXPECT_EQ(Describe(got),
            (std::vector<std::string>{"skeleton/subject_2",
                                      "frame " + std::to_string(s + 3) + ": subject_2,subject_1"}));
  snap = TakeSnapshot(server);
  ASSERT_EQ(snap.skeletons_size(), 2);
  EXPECT_EQ(snap.skeletons(0).revision(), 2u);
}

// The periodic re-publish covers the subjects tracked now: a lost one's definition stops.
TEST(Publisher, PeriodicRepublishSkipsLostSubjects) {
  TestPublisher server(0xabe, /*info_interval_s=*/0.05);
  server.publisher().SetInfo(server.info());
  server.publisher().Start();
  Subscriber sub(server.context(), server.publisher().data_endpoint());
  const uint64_t s = WarmUp(server, sub);
  auto a = OutputFrameWith(s, server.instance_id(), {"subject_1", "subject_2"});
  a->skeletons.push_back(SubjectDef("subject_1"));
  a->skeletons.push_back(SubjectDef("subject_2"));
  server.Push(std::move(a));
  auto b = OutputFrameWith(s + 1, server.instance_id(), {"subject_2"});
  b->events.push_back(SubjectEventOf("subject_1", pb::SubjectEvent::LOST, 1));
  server.Push(std::move(b));
  sub.ReceiveThrough(s + 1);
  int subject_2 = 0, subject_1 = 0, infos = 0;
  const auto until = std::chrono::steady_clock::now() + std::chrono::milliseconds(400);
  while (std::chrono::steady_clock::now() < until) {
    auto m = sub.Receive(50);
    if (!m) continue;
    subject_1 += m->topic == "skeleton/subject_1";
    subject_2 += m->topic == "skeleton/subject_2";
    if (m->topic == wire::kTopicInfo) {
      ++infos;
      pb::ServerInfo info;
      ASSERT_TRUE(info.ParseFromString(m->payload));
      EXPECT_EQ(Names(info.subjects()), (std::vector<std::string>{"subject_2"}));
    }
  }
  EXPECT_GE(subject_2, 2);
  EXPECT_GE(infos, 2);
  EXPECT_EQ(subject_1, 0);
}

// Single-subject mode (today's daemon): SetInfo and SetSkeleton once at start, frames without
// changes. The definition is published at start and in the snapshot; no "subject" messages.
TEST(Publisher, SingleSubjectSetAtStartIsUnchanged) {
  TestPublisher server(0xabf, /*info_interval_s=*/0.05);
  pb::ServerInfo info = server.info();
  info.add_subjects("actor");
  server.publisher().SetInfo(info);
  server.publisher().SetSkeleton(SubjectDef("actor"));
  server.publisher().Start();
  Subscriber sub(server.context(), server.publisher().data_endpoint());
  const uint64_t s = WarmUp(server, sub);
  for (uint64_t k = 0; k < 5; ++k)
    server.Push(OutputFrameWith(s + k, server.instance_id(), {"actor"}));
  int skeletons = 0, frames = 0;
  for (const Message& m : sub.ReceiveThrough(s + 4)) {
    EXPECT_NE(m.topic, wire::kTopicSubject);
    skeletons += m.topic == "skeleton/actor";
    frames += m.topic == wire::kTopicFrame;
    if (m.topic == wire::kTopicInfo) {
      pb::ServerInfo got;
      ASSERT_TRUE(got.ParseFromString(m.payload));
      EXPECT_EQ(Names(got.subjects()), (std::vector<std::string>{"actor"}));
    }
  }
  EXPECT_EQ(frames, 5);
  const pb::Snapshot snap = TakeSnapshot(server);
  EXPECT_EQ(SkeletonSubjects(snap), (std::vector<std::string>{"actor"}));
  EXPECT_EQ(Names(snap.info().subjects()), (std::vector<std::string>{"actor"}));
  EXPECT_EQ(snap.info().instance_id(), server.instance_id());
  EXPECT_EQ(snap.sequence(), s + 4);
  // Re-published every info interval, with the info.
  EXPECT_TRUE(test::WaitFor(
      [&] {
        auto m = sub.Receive(100);
        return m && m->topic == "skeleton/actor";
      },
      5));
}

}  // namespace
}  // namespace mocap
