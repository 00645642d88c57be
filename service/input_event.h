// What sources hand to the processing thread, through the bounded input queue.
#pragma once

#include <cstdint>
#include <vector>

namespace mocap {

struct InputEvent {
  enum class Kind {
    kPose,  // a pose given directly as channel values (the bvh source): no cameras, no IK
  };
  Kind kind = Kind::kPose;
  int64_t arrival_ns =
      0;  // the pipeline's clock: monotonic receive time (replay: the recorded one)
  int64_t received_ns = 0;  // monotonic time it entered this process (latency figures only)
  int64_t frame_number = 0;
  int64_t capture_time_ns = 0;   // rig clock
  std::vector<double> channels;  // kPose: BVH channel values in the skeleton's units
};

}  // namespace mocap
