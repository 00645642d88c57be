// The mocapd executable's command line: config errors refuse to start, naming the field.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

#include "capture/session.h"
#include "ik/bvh.h"
#include "session.pb.h"
#include "tests/service/cli/run_command.h"
#include "tests/service/daemon_fixture.h"
#include "tests/service/test_util.h"

namespace {

using mocap::test::CommandResult;
using mocap::test::RunCommand;

// This program's folder for the files below (removed when it ends).
const std::filesystem::path& Folder() {
  static const std::filesystem::path dir = mocap::test::TempDir("mocapd_main");
  return dir;
}

std::string WriteTemp(const std::string& name, const std::string& text) {
  const auto path = Folder() / name;
  std::ofstream(path) << text;
  return path.string();
}

TEST(MocapdMain, CheckConfigRefusesAnErrorNamingItsField) {
  const std::string path = WriteTemp("bad.yaml", "publish:\n  send_hwm: lots\n");
  const CommandResult run = RunCommand(std::string(MOCAPD_EXECUTABLE) + " --check-config " + path);
  EXPECT_EQ(run.status, 1) << run.output;
  EXPECT_NE(run.output.find(path + ":2: field 'publish.send_hwm': expected an integer"),
            std::string::npos)
      << run.output;
}

TEST(MocapdMain, StartingWithABadConfigExitsNonZero) {
  const std::string path = WriteTemp("unknown.yaml", "input:\n  sourse: zmq\n");
  const CommandResult run =
      RunCommand(std::string(MOCAPD_EXECUTABLE) + " --config " + path + " --duration 1");
  EXPECT_EQ(run.status, 1) << run.output;
  EXPECT_NE(run.output.find("'input.sourse': unknown key"), std::string::npos) << run.output;
}

TEST(MocapdMain, CheckConfigAcceptsAValidFileAndTheDefault) {
  const std::string path =
      WriteTemp("good.yaml", "filter:\n  kind: none\npublish:\n  send_hwm: 4\n");
  const CommandResult run = RunCommand(std::string(MOCAPD_EXECUTABLE) + " --check-config " + path);
  EXPECT_EQ(run.status, 0) << run.output;
  EXPECT_NE(run.output.find("OK"), std::string::npos);
  const std::string defaults = WriteTemp("default.yaml", "");
  const CommandResult print =
      RunCommand(std::string(MOCAPD_EXECUTABLE) + " --print-default-config > " + defaults);
  EXPECT_EQ(print.status, 0);
  EXPECT_EQ(RunCommand(std::string(MOCAPD_EXECUTABLE) + " --check-config " + defaults).status, 0);
}

TEST(MocapdMain, AnInputFpsTheSyntheticRigDoesNotDeliverIsRefused) {
  // The default rig's clip is 30 fps: 60 is its rate at speed 2 only.
  const std::string wrong = WriteTemp("fps_wrong.yaml", "input:\n  fps: 60\n");
  const CommandResult run = RunCommand(std::string(MOCAPD_EXECUTABLE) + " --check-config " + wrong);
  EXPECT_EQ(run.status, 1) << run.output;
  EXPECT_NE(run.output.find(wrong + ": field 'input.fps': 60 fps, but the synthetic source "
                                    "delivers 30 fps"),
            std::string::npos)
      << run.output;
  const std::string right =
      WriteTemp("fps_right.yaml", "input:\n  fps: 60\n  synthetic:\n    speed: 2\n");
  EXPECT_EQ(RunCommand(std::string(MOCAPD_EXECUTABLE) + " --check-config " + right).status, 0);
}

// The bundled-style clip's header with 'Frames: 0' (the bvh source divided by it: SIGFPE).
TEST(MocapdMain, ABvhClipWithNoFramesIsRefusedNamingTheFile) {
  const std::string text = mocap::ReadFileText(mocap::test::DataPath("bvh/walk_turn_left_90f.bvh"));
  const std::string hierarchy = text.substr(0, text.find("Frames:"));
  const std::string clip = WriteTemp("no_frames.bvh", hierarchy + "Frames: 0\nFrame Time: 0.0333333\n");
  const std::string frames_line =
      std::to_string(std::count(hierarchy.begin(), hierarchy.end(), '\n') + 1);
  const std::string config = WriteTemp("no_frames.yaml", "input:\n  source: bvh\n  bvh:\n    clip: " +
                                                             clip + "\nfilter:\n  kind: none\n");
  for (const char* flag : {" --check-config ", " --duration 2 --config "}) {
    const CommandResult run = RunCommand(std::string(MOCAPD_EXECUTABLE) + flag + config);
    EXPECT_EQ(run.status, 1) << run.output;
    EXPECT_NE(run.output.find(clip + ":" + frames_line +
                              ": field 'input.bvh.clip': the clip has no frames"),
              std::string::npos)
        << run.output;
  }
}

// A replayed session with a corrupt record: the input ends there, and the run is no success.
TEST(MocapdMain, ASourceThatFailsExitsNonZeroSayingWhy) {
  const std::string dir = mocap::test::TempDir("mocapd_main_corrupt");
  mocap::Config record = mocap::test::SyntheticConfig();
  record.input.synthetic.realtime = false;
  record.input.synthetic.max_frames = 40;
  record.recording.enabled = true;
  record.recording.dir = dir;
  {
    mocap::Daemon daemon(record);
    daemon.Start();
    ASSERT_TRUE(daemon.WaitFinished(60000));
    daemon.Stop();
  }
  std::string session;
  for (const auto& e : std::filesystem::directory_iterator(dir)) session = e.path().string();
  ASSERT_FALSE(session.empty());
  // The last record's last payload byte (its 4-byte checksum follows): a checksum mismatch.
  {
    std::fstream f(session, std::ios::in | std::ios::out | std::ios::binary);
    f.seekg(-5, std::ios::end);
    const char byte = static_cast<char>(f.get() ^ 0x55);
    f.seekp(-5, std::ios::end);
    f.put(byte);
  }
  const std::string config =
      WriteTemp("corrupt.yaml", "input:\n  source: replay\n  replay:\n    files: [" + session +
                                    "]\n    fast: true\n"
                                    "publish:\n  data_endpoint: 'tcp://127.0.0.1:*'\n"
                                    "  control_endpoint: 'tcp://127.0.0.1:*'\n");
  const CommandResult run =
      RunCommand(std::string(MOCAPD_EXECUTABLE) + " --duration 60 --config " + config);
  EXPECT_EQ(run.status, 1) << run.output;
  EXPECT_NE(run.output.find("mocapd: source replay: " + session + ": byte "), std::string::npos)
      << run.output;
  EXPECT_NE(run.output.find("corrupt record (checksum mismatch)"), std::string::npos)
      << run.output;
}

TEST(MocapdMain, SigtermStopsCleanlyAndClosesTheRecording) {
  const std::filesystem::path& dir = Folder();
  const std::string config = WriteTemp("record.yaml",
                                       "input:\n  synthetic:\n    speed: 4\n"
                                       "filter:\n  kind: one_euro\n"
                                       "publish:\n  data_endpoint: 'tcp://127.0.0.1:*'\n"
                                       "  control_endpoint: 'tcp://127.0.0.1:*'\n"
                                       "viewer:\n  listen: '127.0.0.1:0'\n"
                                       "recording:\n  dir: rec_sigterm\n"
                                       "logging:\n  level: warn\n");
  std::filesystem::remove_all(dir / "rec_sigterm");
  const pid_t child = mocap::test::SpawnMocapd({"--record", "--config", config});
  ASSERT_GT(child, 0);
  const std::string file =
      mocap::test::WaitForFileLargerThan((dir / "rec_sigterm").string(), 100 * 1024);
  kill(child, SIGTERM);
  int status = 0;
  waitpid(child, &status, 0);
  ASSERT_FALSE(file.empty());
  ASSERT_TRUE(WIFEXITED(status));
  EXPECT_EQ(WEXITSTATUS(status), 0);
  mocap::SessionReader reader(file);
  mocap::pb::SessionRecord record;
  uint64_t inputs = 0, outputs = 0;
  while (reader.Next(&record)) {
    inputs += record.has_input();
    outputs += record.has_output();
  }
  EXPECT_FALSE(reader.truncated()) << reader.warning();
  EXPECT_GT(inputs, 100u);
  EXPECT_GT(outputs, 10u);
}

}  // namespace
