// Helpers of the tests that run a daemon (in process or as the mocapd executable).
#pragma once

#include <gtest/gtest.h>
#include <signal.h>
#include <unistd.h>

#include <filesystem>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "ik/input_error.h"
#include "service/clients/cpp/client.h"
#include "service/daemon.h"
#include "tests/service/test_util.h"

namespace mocap::test {

inline ClientOptions ClientFor(const Daemon& daemon) {
  ClientOptions options;
  options.data_endpoint = daemon.data_endpoint();
  options.control_endpoint = daemon.control_endpoint();
  return options;
}

// Starts a daemon on endpoints another one just left (the port may take a moment to be free).
inline bool StartWhenFree(Daemon& daemon) {
  return WaitFor([&] {
    try {
      daemon.Start();
      return true;
    } catch (const InputError&) {
      return false;
    }
  });
}

// Asks for the status until `done` holds; the last status (empty when none came).
inline std::optional<pb::Status> WaitForStatus(Client& client,
                                               const std::function<bool(const pb::Status&)>& done) {
  std::optional<pb::Status> status;
  WaitFor([&] {
    status = client.Status(2000);
    return status && done(*status);
  });
  return status;
}

// Several people, one frame per camera set (lookahead 0), sets far apart in time: each of the
// first `frames` frames with at least `subjects` subjects is out before the next set is in.
// Frame k (its sequence) comes while the cameras have given fewer than cameras (k + 1) views;
// held for the next set, it would come with that many given. False when they do not come.
inline bool FramesGoOutBeforeTheNextSet(Client& client, int cameras, int subjects, int frames) {
  int checked = 0;
  return WaitFor(
      [&] {
        while (auto event = client.Next(10)) {
          if (event->kind != ClientEvent::kFrame || event->frame->subjects_size() < subjects)
            continue;
          const uint64_t k = event->frame->sequence();
          const std::optional<pb::Status> status = client.Status(2000);
          EXPECT_TRUE(status.has_value()) << "frame " << k;
          if (!status) continue;
          EXPECT_LT(status->stats().frames_in(), static_cast<uint64_t>(cameras) * (k + 1))
              << "frame " << k;
          if (++checked >= frames) return true;
        }
        return false;
      },
      30);
}

// Runs the mocapd executable with `args` in a child process; its pid.
inline pid_t SpawnMocapd(const std::vector<std::string>& args) {
  const pid_t child = fork();
  if (child != 0) return child;
  std::vector<char*> argv = {const_cast<char*>(MOCAPD_EXECUTABLE)};
  for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  execv(MOCAPD_EXECUTABLE, argv.data());
  _exit(127);
}

// Waits until a file in `dir` has grown past `bytes`; its path ("" when none did).
inline std::string WaitForFileLargerThan(const std::string& dir, uintmax_t bytes) {
  std::string file;
  WaitFor([&] {
    if (!std::filesystem::exists(dir)) return false;
    for (const auto& e : std::filesystem::directory_iterator(dir)) {
      if (std::filesystem::file_size(e.path()) > bytes) {
        file = e.path().string();
        return true;
      }
    }
    return false;
  });
  return file;
}

}  // namespace mocap::test
