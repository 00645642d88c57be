// The mocapd executable's command line: config errors refuse to start, naming the field.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

namespace {

struct CommandResult {
  int status = -1;
  std::string output;
};

CommandResult RunCommand(const std::string& command) {
  CommandResult run;
  FILE* pipe = popen((command + " 2>&1").c_str(), "r");
  if (pipe == nullptr) return run;
  char buffer[4096];
  size_t n;
  while ((n = fread(buffer, 1, sizeof(buffer), pipe)) > 0) run.output.append(buffer, n);
  const int status = pclose(pipe);
  run.status = WIFEXITED(status) ? WEXITSTATUS(status) : -1;
  return run;
}

std::string WriteTemp(const std::string& name, const std::string& text) {
  const auto dir =
      std::filesystem::temp_directory_path() / ("mocapd_main_" + std::to_string(getpid()));
  std::filesystem::create_directories(dir);
  const auto path = dir / name;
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

}  // namespace
