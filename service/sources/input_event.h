// What sources hand to the processing thread, through the bounded input queue. Events are
// pooled and reused: their buffers keep their capacity from frame to frame.
#pragma once

#include <cstdint>
#include <vector>

#include "capture/keypoint_frame.h"

namespace mocap {

struct InputEvent {
  enum class Kind {
    kCamera,  // one camera's 2D keypoints (detectors, synthetic rig, replay, OpenPose)
    kPose,    // a pose given directly as channel values (the bvh source): no cameras, no IK
  };
  Kind kind = Kind::kCamera;
  // The pipeline's clock: monotonic receive time, or the recorded / simulated one when
  // replaying. Frame assembly times out on it, so a replay assembles as the live run did.
  int64_t arrival_ns = 0;
  int64_t received_ns = 0;       // monotonic time it entered this process (latency figures only)
  CameraFrame2D camera;          // kCamera (camera.arrival_time_ns is set from arrival_ns)
  int64_t frame_number = 0;      // kPose
  int64_t capture_time_ns = 0;   // kPose
  std::vector<double> channels;  // kPose: BVH channel values in the skeleton's units
};

}  // namespace mocap
