// Detector keypoints over ZeroMQ: the socket side of capture/keypoint_message.h.
//
// Every PUB message is ONE ZeroMQ frame: topic + '\0' + protobuf bytes (docs/protocol.md,
// section 9), so subscribers can conflate and topic prefixes never collide ("kp2d/cam_1\0"
// does not match "kp2d/cam_10\0"). Detectors publish pb::Keypoints2D on "kp2d/<camera>",
// one topic per camera; `mocap synth` also publishes its ground truth (pb::GroundTruth) on
// "synth/truth". Sockets belong to the thread that made them; the caller owns the one
// zmq::context_t of the process.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <string_view>
#include <zmq.hpp>

#include "capture/calibration.h"
#include "capture/keypoint_frame.h"
#include "capture/keypoint_message.h"

namespace mocap {

namespace pb {
class Keypoints2D;
}

inline constexpr std::string_view kKeypointTopicPrefix = "kp2d/";
inline constexpr std::string_view kTruthTopic = "synth/truth";

// "kp2d/<camera>".
std::string KeypointTopic(std::string_view camera);
// topic + '\0' + payload.
std::string JoinTopic(std::string_view topic, std::string_view payload);
// Splits a received frame at its first '\0'; false when it has none.
bool SplitTopic(std::string_view frame, std::string_view* topic, std::string_view* payload);

// Nanoseconds on a monotonic clock: the arrival stamp of received frames by default.
int64_t SteadyNowNs();

class KeypointPublisher {
 public:
  // Binds a PUB socket to `endpoint` ("tcp://*:5555", "ipc:///tmp/kp2d", "inproc://x").
  // Throws zmq::error_t when it cannot.
  KeypointPublisher(zmq::context_t& context, const std::string& endpoint, int send_hwm = 1000);
  ~KeypointPublisher();

  // Never blocks: false when the message was dropped (a subscriber at its high-water mark).
  bool Publish(std::string_view topic, std::string_view payload);
  // The frame as pb::Keypoints2D on its camera's topic.
  bool PublishFrame(const CameraFrame2D& frame, const Rig& rig);

 private:
  zmq::socket_t socket_;
  std::string buffer_;
  std::unique_ptr<pb::Keypoints2D> message_;
};

class KeypointSubscriber {
 public:
  enum class Result { kFrame, kDropped, kTimeout };

  // Connects a SUB socket to `endpoint` and subscribes to "kp2d/<camera>\0" for every camera
  // of the decoder's rig. `clock` stamps arrivals (default SteadyNowNs).
  KeypointSubscriber(zmq::context_t& context, const std::string& endpoint,
                     Keypoints2DDecoder& decoder, std::function<int64_t()> clock = SteadyNowNs);

  // Waits up to `timeout_ms` (0: only what is queued) for one message and decodes it into
  // `frame`. kDropped: it did not decode (counted in the decoder's stats) or had no topic.
  Result Receive(int timeout_ms, CameraFrame2D* frame);
  uint64_t frames_without_topic() const { return frames_without_topic_; }

 private:
  zmq::socket_t socket_;
  Keypoints2DDecoder& decoder_;
  std::function<int64_t()> clock_;
  zmq::message_t message_;
  uint64_t frames_without_topic_ = 0;
};

}  // namespace mocap
