// mocap echo | record-bvh | status | record | keygen against an in-process daemon.
#include <gtest/gtest.h>

#include <atomic>
#include <nlohmann/json.hpp>
#include <regex>
#include <thread>
#include <sstream>

#include "ik/bvh.h"
#include "ik/fk.h"
#include "service/clients/cpp/curve_keys.h"
#include "service/daemon.h"
#include "tests/service/cli/run_command.h"
#include "tests/service/output/subject_frames.h"
#include "tests/service/test_util.h"

namespace mocap {
namespace {

std::string Endpoints(const Daemon& daemon) {
  return " --data-endpoint " + daemon.data_endpoint() + " --control-endpoint " +
         daemon.control_endpoint();
}

TEST(MocapEcho, ShowsWhatArrivesAndStopsByItself) {
  Daemon daemon(test::BvhConfig(test::DataPath("bvh/walk_turn_left_90f.bvh")));
  daemon.Start();
  const test::CommandResult run =
      test::RunCommand(std::string(MOCAP_EXECUTABLE) +
                       " echo --frames 30 --duration 30 --interval 0.2" + Endpoints(daemon));
  EXPECT_EQ(run.status, 0) << run.output;
  EXPECT_NE(run.output.find("actor"), std::string::npos) << run.output;
  EXPECT_NE(run.output.find(" fps"), std::string::npos) << run.output;
  EXPECT_NE(run.output.find("synced yes"), std::string::npos) << run.output;
  // The summary line counts the frames the client took in: it stops once 30 were shown, and a
  // few more may have come in the same receive (frames held while the snapshot was pending
  // arrive at once), never a second run's worth (the clip has 90 frames at 30 fps).
  std::smatch summary;
  ASSERT_TRUE(std::regex_search(run.output, summary, std::regex(R"(mocap echo: (\d+) frames,)")))
      << run.output;
  const int frames = std::stoi(summary[1]);
  EXPECT_GE(frames, 30) << run.output;
  EXPECT_LT(frames, 90) << run.output;
}

// Several people (a publisher playing subject_2 in and out every 0.4 s): every subject is listed
// while tracked, each appearance and loss is a line, and a lost subject leaves the table.
TEST(MocapEcho, ListsEverySubjectAndTheirComingsAndGoings) {
  test::TestPublisher server(0x9999);
  test::SubjectScript script(server);
  script.Start();
  const test::CommandResult run = test::RunCommand(
      std::string(MOCAP_EXECUTABLE) + " echo --duration 1.6 --interval 0.1 --data-endpoint " +
      server.publisher().data_endpoint() + " --control-endpoint " +
      server.publisher().control_endpoint());
  script.Stop();
  EXPECT_EQ(run.status, 0) << run.output;
  EXPECT_NE(run.output.find("subject subject_2 appeared at frame "), std::string::npos)
      << run.output;
  EXPECT_NE(run.output.find("subject subject_2 lost at frame "), std::string::npos) << run.output;
  // Tables (a "server" line and a line per subject) between a loss and the next appearance do
  // not list subject_2; some table lists both.
  std::istringstream lines(run.output);
  std::string line;
  bool subject_2_tracked = true, both = false, in_table = false, saw_1 = false;
  int tables_after_loss = 0;
  while (std::getline(lines, line)) {
    if (line.rfind("subject subject_2 lost", 0) == 0) subject_2_tracked = false;
    if (line.rfind("subject subject_2 appeared", 0) == 0) subject_2_tracked = true;
    if (line.rfind("server ", 0) == 0) {
      in_table = true;
      saw_1 = false;
      if (!subject_2_tracked) ++tables_after_loss;
      continue;
    }
    if (!in_table || line.rfind("  ", 0) != 0) {
      in_table = false;
      continue;
    }
    if (line.rfind("  subject_1 ", 0) == 0) saw_1 = true;
    if (line.rfind("  subject_2 ", 0) == 0) {
      EXPECT_TRUE(subject_2_tracked) << "listed after its loss: " << line << "\n" << run.output;
      both = both || saw_1;
    }
  }
  EXPECT_TRUE(both) << run.output;
  EXPECT_GT(tables_after_loss, 0) << run.output;
}

TEST(MocapEcho, FailsWhenNothingArrives) {
  const test::CommandResult run =
      test::RunCommand(std::string(MOCAP_EXECUTABLE) +
                       " echo --duration 0.5 --data-endpoint tcp://127.0.0.1:9 "
                       "--control-endpoint tcp://127.0.0.1:10");
  EXPECT_EQ(run.status, 1) << run.output;
  EXPECT_NE(run.output.find("0 frames"), std::string::npos) << run.output;
}

// Several people with --all: a file per subject, each with its own poses; a subject whose bone
// lengths are fitted anew (a new revision every 60 frames, its spine 1 cm longer each time)
// goes on in its file, written with the latest lengths; before, the take ended there.
TEST(MocapRecordBvh, AllWritesAFilePerSubjectAndFollowsNewBoneLengths) {
  test::TestPublisher server(0x7777);
  server.publisher().SetInfo(server.info());
  server.publisher().Start();
  std::atomic<bool> stop{false};
  std::thread script([&] {
    uint32_t revision = 1;
    for (uint64_t sequence = 1; !stop; ++sequence) {
      const uint64_t k = (sequence - 1) % 60;
      if (k == 30) ++revision;
      auto out = std::make_unique<OutputFrame>();
      out->last_arrival_ns = out->enqueue_ns = MonotonicNs();
      out->frame.set_sequence(sequence);
      out->frame.set_frame_number(static_cast<int64_t>(sequence));
      out->frame.set_instance_id(server.instance_id());
      *out->frame.add_subjects() = test::SubjectPoseAt("subject_1", 0.0, revision);
      if (k >= 10 && k < 40) *out->frame.add_subjects() = test::SubjectPoseAt("subject_2", 1.0);
      if (sequence == 1 || k == 30)
        out->skeletons.push_back(test::SubjectDef("subject_1", revision, 0.29 + 0.01 * revision));
      if (sequence == 1) out->skeletons.push_back(test::SubjectDef("subject_2"));
      server.Push(std::move(out));
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
  });
  const std::string dir = test::TempDir("record_bvh_all");
  const test::CommandResult run = test::RunCommand(
      std::string(MOCAP_EXECUTABLE) + " record-bvh --all --frames 150 --duration 20 --out " +
      dir + "/take.bvh --data-endpoint " + server.publisher().data_endpoint() +
      " --control-endpoint " + server.publisher().control_endpoint());
  stop = true;
  script.join();
  ASSERT_EQ(run.status, 0) << run.output;
  std::smatch last;
  ASSERT_TRUE(std::regex_search(run.output, last,
                                std::regex(R"(subject_1, \d+ frames.*skeleton revision (\d+))")))
      << run.output;
  const int revision = std::stoi(last[1]);
  EXPECT_GE(revision, 3) << "150 frames of 60-frame cycles cross two new revisions\n"
                         << run.output;
  const Bvh one = ReadBvh(dir + "/take_subject_1.bvh");
  const Bvh two = ReadBvh(dir + "/take_subject_2.bvh");
  EXPECT_GE(one.motion.num_frames, 150) << run.output;
  const int spine = one.skeleton.Find("Spine");
  ASSERT_GE(spine, 0);
  EXPECT_NEAR(one.skeleton.offset(spine).y(), 29.0 + revision, 1e-6) << "cm";
  // Each file has its own subject: subject_2 stands 1 m along x; it came and went, and the
  // frames it was not in hold its last pose, so its take is no longer than subject_1's.
  EXPECT_NEAR(one.motion.frame(0)[0], 0.0, 1e-9);
  EXPECT_NEAR(two.motion.frame(0)[0], 100.0, 1e-9);
  EXPECT_GT(two.motion.num_frames, 0);
  EXPECT_LE(two.motion.num_frames, one.motion.num_frames);
  EXPECT_NEAR(two.skeleton.offset(spine).y(), 30.0, 1e-6);
}

TEST(MocapRecordBvh, WritesTheStreamAsBvh) {
  const std::string clip = test::DataPath("bvh/walk_turn_left_90f.bvh");
  Daemon daemon(test::BvhConfig(clip));
  daemon.Start();
  const std::string out = test::TempDir("record_bvh") + "/take.bvh";
  const test::CommandResult run = test::RunCommand(
      std::string(MOCAP_EXECUTABLE) + " record-bvh --frames 40 --out " + out + Endpoints(daemon));
  ASSERT_EQ(run.status, 0) << run.output;
  const Bvh recorded = ReadBvh(out);
  const Bvh original = ReadBvh(clip);
  EXPECT_GE(recorded.motion.num_frames, 40);
  EXPECT_NEAR(recorded.motion.fps(), 30.0, 0.01);
  ASSERT_EQ(recorded.skeleton.num_joints(), original.skeleton.num_joints());
  // The first recorded frame is some frame of the clip: find it, then every joint agrees (cm).
  WorldPose a, b;
  ForwardKinematics(recorded.skeleton, recorded.motion.frame(0), &a);
  int match = -1;
  for (int f = 0; f < original.motion.num_frames && match < 0; ++f) {
    ForwardKinematics(original.skeleton, original.motion.frame(f), &b);
    double worst = 0;
    for (size_t j = 0; j < a.position.size(); ++j)
      worst = std::max(worst, (a.position[j] - b.position[j]).norm());
    if (worst < 1e-3) match = f;
  }
  ASSERT_GE(match, 0) << "the first recorded frame is no frame of the clip";
  for (int i = 1; i < 10 && match + i < original.motion.num_frames; ++i) {
    ForwardKinematics(recorded.skeleton, recorded.motion.frame(i), &a);
    ForwardKinematics(original.skeleton, original.motion.frame(match + i), &b);
    for (size_t j = 0; j < a.position.size(); ++j)
      EXPECT_LT((a.position[j] - b.position[j]).norm(), 1e-3);
  }
}

TEST(MocapStatus, PrintsTextAndJson) {
  Daemon daemon(test::BvhConfig(test::DataPath("bvh/walk_turn_left_90f.bvh")));
  daemon.Start();
  test::CommandResult run =
      test::RunCommand(std::string(MOCAP_EXECUTABLE) + " status" + Endpoints(daemon));
  ASSERT_EQ(run.status, 0) << run.output;
  EXPECT_NE(run.output.find("source bvh"), std::string::npos) << run.output;
  // The bvh source has no IK: nothing failed, nothing was dropped.
  EXPECT_NE(run.output.find("ik: failures 0, outlier keypoints dropped 0"), std::string::npos)
      << run.output;
  run = test::RunCommand(std::string(MOCAP_EXECUTABLE) + " status --json" + Endpoints(daemon));
  ASSERT_EQ(run.status, 0) << run.output;
  const nlohmann::json status = nlohmann::json::parse(run.output);
  EXPECT_EQ(status["info"]["source"], "bvh");
  // Counters that are still 0 are printed, not left out.
  EXPECT_EQ(status["stats"]["malformed_messages"], "0") << run.output;
  EXPECT_EQ(status["stats"]["ik_outlier_keypoints"], "0") << run.output;
  run = test::RunCommand(std::string(MOCAP_EXECUTABLE) + " record start" + Endpoints(daemon));
  EXPECT_EQ(run.status, 1) << run.output;  // the bvh source has nothing to record
  EXPECT_NE(run.output.find("no camera input"), std::string::npos) << run.output;
  run = test::RunCommand(std::string(MOCAP_EXECUTABLE) +
                         " status --control-endpoint tcp://127.0.0.1:9");
  EXPECT_EQ(run.status, 1);
  EXPECT_NE(run.output.find("no answer"), std::string::npos) << run.output;
}

// CURVE end to end: a daemon bound beyond loopback with a key, a client with its public key.
TEST(MocapKeygen, KeysSecureTheDaemon) {
  const std::string base = test::TempDir("keygen") + "/server";
  test::CommandResult run = test::RunCommand(std::string(MOCAP_EXECUTABLE) + " keygen " + base);
  ASSERT_EQ(run.status, 0) << run.output;
  Config config = test::BvhConfig(test::DataPath("bvh/walk_turn_left_90f.bvh"));
  config.publish.data_endpoint = "tcp://0.0.0.0:*";
  config.publish.control_endpoint = "tcp://0.0.0.0:*";
  EXPECT_THROW(CheckConfig(config), InputError);  // no key: refused
  config.publish.curve_secret_key_file = base + ".secret";
  Daemon daemon(config);
  daemon.Start();
  const std::string port_data = daemon.data_endpoint().substr(daemon.data_endpoint().rfind(':'));
  const std::string port_control =
      daemon.control_endpoint().substr(daemon.control_endpoint().rfind(':'));
  const std::string endpoints = " --data-endpoint tcp://127.0.0.1" + port_data +
                                " --control-endpoint tcp://127.0.0.1" + port_control;
  run =
      test::RunCommand(std::string(MOCAP_EXECUTABLE) +
                       " echo --frames 10 --duration 20 --server-key " + base + ".pub" + endpoints);
  EXPECT_EQ(run.status, 0) << run.output;
  // Without the key the handshake never completes: nothing arrives.
  run = test::RunCommand(std::string(MOCAP_EXECUTABLE) + " echo --duration 1" + endpoints);
  EXPECT_EQ(run.status, 1) << run.output;
}

}  // namespace
}  // namespace mocap
