#include "service/output/recorder.h"

#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>

#include "capture/session.h"
#include "service/clients/cpp/client.h"
#include "service/daemon.h"
#include "session.pb.h"
#include "tests/service/daemon_fixture.h"
#include "tests/service/test_util.h"

namespace mocap {
namespace {

TEST(Recorder, StartAndStopThroughTheControlSocket) {
  Config config = test::SyntheticConfig();
  Daemon daemon(config);
  daemon.Start();
  Client client(test::ClientFor(daemon));
  const std::string path = test::TempDir("control") + "/take.mocap";
  pb::ControlRequest start;
  start.mutable_start_recording()->set_path(path);
  auto reply = client.Request(start, 5000);
  ASSERT_TRUE(reply.has_value());
  ASSERT_TRUE(reply->ok()) << reply->error();
  EXPECT_TRUE(reply->recording().active());
  EXPECT_EQ(reply->recording().path(), path);
  // A second start is refused while recording.
  reply = client.Request(start, 5000);
  ASSERT_TRUE(reply.has_value());
  EXPECT_FALSE(reply->ok());
  EXPECT_NE(reply->error().find("already recording"), std::string::npos);
  ASSERT_TRUE(test::WaitFor([&] {
    auto status = client.Status(2000);
    return status && status->recording().records_written() > 200;
  }));
  pb::ControlRequest stop;
  stop.mutable_stop_recording();
  reply = client.Request(stop, 5000);
  ASSERT_TRUE(reply.has_value());
  ASSERT_TRUE(reply->ok()) << reply->error();
  EXPECT_FALSE(reply->recording().active());
  const uint64_t written = reply->recording().records_written();
  EXPECT_GT(written, 200u);
  reply = client.Request(stop, 5000);
  ASSERT_TRUE(reply.has_value());
  EXPECT_FALSE(reply->ok());  // not recording any more
  daemon.Stop();

  SessionReader reader(path);
  EXPECT_EQ(reader.header().rig.size(), 8);
  EXPECT_EQ(reader.header().keypoint_layout, "HALPE_26");
  pb::SessionRecord record;
  uint64_t inputs = 0, outputs = 0, truth = 0, records = 0;
  while (reader.Next(&record)) {
    ++records;
    inputs += record.has_input();
    outputs += record.has_output() && record.output().type() == kOutputFrameType;
    truth += record.has_truth();
  }
  EXPECT_FALSE(reader.truncated());
  EXPECT_EQ(records, written);
  EXPECT_GT(inputs, 100u);
  EXPECT_GT(outputs, 10u);
  EXPECT_GT(truth, 10u);  // the synthetic rig knows the ground truth
}

TEST(Recorder, KilledDaemonLeavesAReadableFile) {
  const std::string dir = test::TempDir("killed");
  const std::string config_path = dir + "/mocapd.yaml";
  std::ofstream(config_path)
      << "input:\n  synthetic:\n    speed: 4\nfilter:\n  kind: one_euro\n"
         "publish:\n  data_endpoint: 'tcp://127.0.0.1:*'\n  control_endpoint: 'tcp://127.0.0.1:*'\n"
         "viewer:\n  listen: '127.0.0.1:0'\n"
         "recording:\n  enabled: true\n  dir: "
      << dir << "/rec\nlogging:\n  level: warn\n  stats_interval_s: 0\n";
  // Wait until the recording has some size, then SIGKILL: no chance to flush or close.
  const pid_t child = test::SpawnMocapd({"--config", config_path});
  ASSERT_GT(child, 0);
  const std::string file = test::WaitForFileLargerThan(dir + "/rec", 200 * 1024);
  kill(child, SIGKILL);
  int status = 0;
  waitpid(child, &status, 0);
  ASSERT_FALSE(file.empty()) << "no recording grew in " << dir;
  SessionReader reader(file);
  pb::SessionRecord record;
  uint64_t inputs = 0;
  while (reader.Next(&record)) inputs += record.has_input();
  EXPECT_GT(inputs, 100u);
  if (reader.truncated()) {
    EXPECT_FALSE(reader.warning().empty());
  }
}

}  // namespace
}  // namespace mocap
