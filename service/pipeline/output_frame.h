// What the processing thread hands to the publisher: the Frame to send plus the monotonic
// times the latency figures are computed from.
#pragma once

#include <cstdint>

#include "mocap.pb.h"

namespace mocap {

struct OutputFrame {
  pb::Frame frame;
  int64_t last_arrival_ns = 0;  // monotonic: last camera frame (or pose) of this frame received
  int64_t enqueue_ns = 0;       // monotonic: handed to the publisher
};

}  // namespace mocap
