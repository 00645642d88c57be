// Helpers of the service tests: configs on ephemeral loopback ports, waiting on conditions.
#pragma once

#include <spdlog/spdlog.h>

#include <unistd.h>

#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <functional>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "service/config.h"
#include "tests/ik/test_paths.h"

namespace mocap::test {

// The embedded default, bound to ports the system picks, heartbeats every 0.2 s, no viewer,
// logging quietly without a stats line.
inline Config QuietLoopbackConfig() {
  spdlog::set_level(spdlog::level::warn);
  Config c = DefaultConfig();
  c.source = "test";
  c.publish.data_endpoint = "tcp://127.0.0.1:*";
  c.publish.control_endpoint = "tcp://127.0.0.1:*";
  c.publish.heartbeat_interval_s = 0.2;
  c.viewer.listen = "";  // tests that want the viewer give it a port of its own
  c.logging.stats_interval_s = 0;
  c.logging.level = "warn";
  // The service's mechanics, not the denoiser: the classical filter runs at any stream rate
  // (the model only at the rate it was trained at; tests that want it say so).
  c.filter.kind = "one_euro";
  c.filter.lookahead = 0;
  return c;
}

// The bvh source on `clip` (a committed test clip), no filter.
inline Config BvhConfig(const std::string& clip, bool realtime = true) {
  Config c = QuietLoopbackConfig();
  c.input.source = SourceKind::kBvh;
  c.input.bvh.clip = clip;
  c.input.bvh.realtime = realtime;
  c.filter.kind = "none";
  return c;
}

// The synthetic rig on the committed 90-frame walk, realtime at `speed`.
inline Config SyntheticConfig(double speed = 2.0) {
  Config c = QuietLoopbackConfig();
  c.input.synthetic.clip = DataPath("bvh/walk_turn_left_90f.bvh");
  c.input.synthetic.speed = speed;
  return c;
}

// A fresh folder under the system's temporary directory, unique per process and name, removed
// when the test program ends (MOCAP_KEEP_TEST_DIRS=1 keeps them, to look at after a failure).
inline std::string TempDir(const std::string& name) {
  struct Made {
    const pid_t owner = getpid();
    std::mutex mutex;
    std::vector<std::string> dirs;
    ~Made() {
      if (getpid() != owner || std::getenv("MOCAP_KEEP_TEST_DIRS")) return;  // a forked child's
      std::error_code ignored;
      for (const std::string& dir : dirs) std::filesystem::remove_all(dir, ignored);
    }
  };
  static Made made;
  const std::string dir = (std::filesystem::temp_directory_path() /
                           ("mocap_service_test_" + std::to_string(getpid()) + "_" + name))
                              .string();
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  std::lock_guard<std::mutex> lock(made.mutex);
  made.dirs.push_back(dir);
  return dir;
}

// Polls `done` every few ms until it holds or `timeout_s` passes (generous: machines are noisy).
inline bool WaitFor(const std::function<bool()>& done, double timeout_s = 20.0) {
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::duration<double>(timeout_s);
  while (std::chrono::steady_clock::now() < deadline) {
    if (done()) return true;
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  }
  return done();
}

}  // namespace mocap::test
