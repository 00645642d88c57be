// mocapd --record, then mocap replay --verify: the executables end to end.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "tests/service/cli/run_command.h"
#include "tests/service/test_util.h"

namespace mocap {
namespace {

TEST(MocapReplay, VerifiesARecordingOfTheDaemon) {
  const std::string dir = test::TempDir("replay_cli");
  std::ofstream(dir + "/mocapd.yaml")
      << "input:\n  synthetic:\n    clip: " << test::DataPath("bvh/walk_turn_left_90f.bvh")
      << "\n    loop: false\n    speed: 3\n"
         "filter:\n  kind: one_euro\n"
         "publish:\n  data_endpoint: 'tcp://127.0.0.1:*'\n  control_endpoint: 'tcp://127.0.0.1:*'\n"
         "viewer:\n  listen: '127.0.0.1:0'\n"
         "recording:\n  dir: rec\nlogging:\n  level: warn\n";
  test::CommandResult run = test::RunCommand(std::string(MOCAPD_EXECUTABLE) +
                                             " --record --config " + dir + "/mocapd.yaml");
  ASSERT_EQ(run.status, 0) << run.output;  // the clip ends: mocapd stops by itself
  std::string file;
  for (const auto& e : std::filesystem::directory_iterator(dir + "/rec")) file = e.path().string();
  ASSERT_FALSE(file.empty());
  const std::string replay =
      std::string(MOCAP_EXECUTABLE) +
      " replay --fast --verify --data-endpoint 'tcp://127.0.0.1:*' --control-endpoint "
      "'tcp://127.0.0.1:*' --viewer-listen 127.0.0.1:0 ";
  run = test::RunCommand(replay + file);
  EXPECT_EQ(run.status, 0) << run.output;
  EXPECT_NE(run.output.find("output frames identical to the recording"), std::string::npos)
      << run.output;
  // A session cut short still replays, up to its last whole record (and then differs).
  const auto size = std::filesystem::file_size(file);
  std::filesystem::copy_file(file, dir + "/cut.mocap");
  std::filesystem::resize_file(dir + "/cut.mocap", size * 2 / 3);
  run = test::RunCommand(replay + dir + "/cut.mocap");
  EXPECT_EQ(run.status, 1) << run.output;
  EXPECT_NE(run.output.find("replayed"), std::string::npos) << run.output;
  run = test::RunCommand(replay + dir + "/mocapd.yaml");
  EXPECT_EQ(run.status, 1) << run.output;
  EXPECT_NE(run.output.find("mocapd.yaml"), std::string::npos) << run.output;
}

}  // namespace
}  // namespace mocap
