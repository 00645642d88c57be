// Clocks of the daemon. Monotonic time orders and measures events inside one process
// (arrival times, latencies); realtime (CLOCK_REALTIME) is what goes on the wire as
// publish and server times, so clients on other hosts can relate it to their own clocks.
#pragma once

#include <chrono>
#include <cstdint>

namespace mocap {

inline int64_t MonotonicNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

inline int64_t RealtimeNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

inline constexpr int64_t kNsPerMs = 1000000;
inline constexpr int64_t kNsPerS = 1000000000;

}  // namespace mocap
