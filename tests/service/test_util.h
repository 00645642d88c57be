// Helpers of the service tests: configs on ephemeral loopback ports, waiting on conditions.
#pragma once

#include <spdlog/spdlog.h>

#include <chrono>
#include <functional>
#include <string>
#include <thread>

#include "service/config.h"
#include "tests/ik/test_paths.h"

namespace mocap::test {

// A config for the bvh source on `clip` (a committed test clip), bound to ports the system
// picks, logging quietly, no stats line.
inline Config BvhConfig(const std::string& clip, bool realtime = true) {
  spdlog::set_level(spdlog::level::warn);
  Config c = DefaultConfig();
  c.source = "test";
  c.input.source = SourceKind::kBvh;
  c.input.bvh.clip = clip;
  c.input.bvh.realtime = realtime;
  c.filter.kind = "none";
  c.publish.data_endpoint = "tcp://127.0.0.1:*";
  c.publish.control_endpoint = "tcp://127.0.0.1:*";
  c.publish.heartbeat_interval_s = 0.2;
  c.logging.stats_interval_s = 0;
  c.logging.level = "warn";
  return c;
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
