// 2D detectors over ZeroMQ (input.source: zmq): one SUB socket connected to every detector
// endpoint, subscribed to "kp2d/<camera>" for the rig's cameras. Each message is ONE frame,
// "kp2d/<camera>" + '\0' + Keypoints2D bytes. What cannot be used is counted and dropped:
// oversized (over input.zmq.max_message_bytes), malformed (no topic, unparsable protobuf),
// wrong layout (another layout, or a keypoint count that is not whole people), invalid
// (unknown camera, a topic naming another camera than the message, NaN, bad image size).
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "capture/calibration.h"
#include "capture/keypoint_message.h"
#include "service/sources/source.h"

namespace mocap {

class ZmqSource : public Source {
 public:
  // `rig` and `layout` outlive the source.
  ZmqSource(const ZmqInputConfig& config, const Rig& rig, const KeypointLayout& layout, double fps);
  void Run(const SourceContext& ctx) override;
  double fps() const override { return fps_; }
  std::vector<std::string> cameras() const override { return rig_.Names(); }
  std::string name() const override { return "zmq"; }

 private:
  ZmqInputConfig config_;
  const Rig rig_;  // a copy: the caller's may move
  const KeypointLayout& layout_;
  double fps_;
};

}  // namespace mocap
