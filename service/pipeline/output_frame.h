// What the processing thread hands to the publisher: the Frame to send, the subject changes
// that come with it, plus the monotonic times the latency figures are computed from.
#pragma once

#include <cstdint>
#include <vector>

#include "mocap.pb.h"

namespace mocap {

struct OutputFrame {
  pb::Frame frame;
  // Subject changes, published before the frame in this order: each new or changed
  // definition on "skeleton/<subject>" (added to or replacing the snapshot's), then each event
  // on "subject" (a LOST subject's definition leaves the snapshot; ServerInfo.subjects follows
  // both). Empty on almost every frame; a recycled frame is cleared by its producer.
  std::vector<pb::SkeletonDef> skeletons;
  std::vector<pb::SubjectEvent> events;
  int64_t last_arrival_ns = 0;  // monotonic: last camera frame (or pose) of this frame received
  int64_t enqueue_ns = 0;       // monotonic: handed to the publisher
};

}  // namespace mocap
