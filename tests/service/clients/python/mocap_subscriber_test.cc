// The Python example subscriber (service/clients/python/mocap_subscriber.py) against a running
// daemon, with Debian's python3-zmq and python3-protobuf.
#include <gtest/gtest.h>

#include <filesystem>

#include "service/clients/cpp/curve_keys.h"
#include "service/daemon.h"
#include "tests/service/cli/run_command.h"
#include "tests/service/output/subject_frames.h"
#include "tests/service/test_util.h"

namespace mocap {
namespace {

// It generates mocap_pb2 into a temporary folder (none is on the path here) and leaves none
// behind.
TEST(MocapSubscriberPy, ReceivesFramesAfterTheSnapshot) {
  Daemon daemon(test::BvhConfig(test::DataPath("bvh/walk_turn_left_90f.bvh")));
  daemon.Start();
  const std::string tmp = test::TempDir("py_tmpdir");
  const test::CommandResult run = test::RunCommand(
      "TMPDIR=" + tmp + " " + std::string(MOCAP_PYTHON3) + " " + MOCAP_SOURCE_DIR +
      "/service/clients/python/mocap_subscriber.py" + " --frames 20 --unity --data-endpoint " +
      daemon.data_endpoint() + " --control-endpoint " + daemon.control_endpoint());
  ASSERT_EQ(run.status, 0) << run.output;
  EXPECT_NE(run.output.find("synced with instance"), std::string::npos) << run.output;
  EXPECT_NE(run.output.find("bvh source"), std::string::npos) << run.output;
  EXPECT_NE(run.output.find("actor TRACKING_OK Hips at"), std::string::npos) << run.output;
  EXPECT_NE(run.output.find("20 frames, 0 missed, 0 restarts"), std::string::npos) << run.output;
  EXPECT_TRUE(std::filesystem::is_empty(tmp)) << "mocap_pb2's folder left in " << tmp;
}

// CURVE: with the server's public key file (as mocap keygen writes it) frames arrive; without
// it the snapshot never comes and the script says so.
TEST(MocapSubscriberPy, ServerKeyFileSecuresTheLink) {
  const std::string base = test::TempDir("py_curve") + "/server";
  WriteCurveKeyFiles(base, GenerateCurveKeyPair());
  Config config = test::BvhConfig(test::DataPath("bvh/walk_turn_left_90f.bvh"));
  config.publish.curve_secret_key_file = base + ".secret";
  Daemon daemon(config);
  daemon.Start();
  const std::string script = std::string(MOCAP_PYTHON3) + " " + MOCAP_SOURCE_DIR +
                             "/service/clients/python/mocap_subscriber.py --data-endpoint " +
                             daemon.data_endpoint() + " --control-endpoint " +
                             daemon.control_endpoint();
  test::CommandResult run = test::RunCommand(script + " --frames 5 --server-key " + base + ".pub");
  ASSERT_EQ(run.status, 0) << run.output;
  EXPECT_NE(run.output.find("5 frames, 0 missed"), std::string::npos) << run.output;
  run = test::RunCommand(script + " --frames 5");
  EXPECT_EQ(run.status, 1) << run.output;
  EXPECT_NE(run.output.find("no snapshot from " + daemon.control_endpoint()), std::string::npos)
      << run.output;
}

// Several people (the publisher playing subject_2 in and out every 0.4 s): the script prints
// each subject event with the subjects it then tracks, and every subject of each frame.
TEST(MocapSubscriberPy, FollowsSubjectsThatComeAndGo) {
  test::TestPublisher server(0x7777);
  test::SubjectScript script(server);
  script.Start();
  const test::CommandResult run =
      test::RunCommand(std::string(MOCAP_PYTHON3) + " " + MOCAP_SOURCE_DIR +
                       "/service/clients/python/mocap_subscriber.py --frames 100 --data-endpoint " +
                       server.publisher().data_endpoint() + " --control-endpoint " +
                       server.publisher().control_endpoint());
  script.Stop();
  ASSERT_EQ(run.status, 0) << run.output;
  EXPECT_NE(run.output.find("subject subject_2 appeared at frame "), std::string::npos)
      << run.output;
  EXPECT_NE(run.output.find("(tracked: subject_1, subject_2)"), std::string::npos) << run.output;
  EXPECT_NE(run.output.find("subject subject_2 lost at frame "), std::string::npos) << run.output;
  EXPECT_NE(run.output.find("(tracked: subject_1)\n"), std::string::npos) << run.output;
  EXPECT_NE(run.output.find("subject_2 TRACKING_OK Hips at"), std::string::npos) << run.output;
  EXPECT_NE(run.output.find("subject_1 TRACKING_OK Hips at"), std::string::npos) << run.output;
}

}  // namespace
}  // namespace mocap
