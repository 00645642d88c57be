// Running the command-line tools from tests: exit status and everything they printed.
#pragma once

#include <sys/wait.h>

#include <cstdio>
#include <string>

namespace mocap::test {

struct CommandResult {
  int status = -1;  // exit status; -1 when killed by a signal
  std::string output;
};

inline CommandResult RunCommand(const std::string& command) {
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

}  // namespace mocap::test
