// Detector messages (pb::Keypoints2D, proto/mocap.proto) to and from per-camera frames.
//
// The socket side (one ZeroMQ topic per camera, "kp2d/<camera>") lives in service/; this
// is the part that needs no socket: decoding the bytes, validating them against the rig and
// the layout, and counting what had to be dropped. A message is dropped whole when its bytes
// do not parse, its camera is not in the rig, its layout is not the rig's, its keypoint count
// is not a whole number of people in that layout, a value is NaN or infinite, a confidence
// is negative, or its image size disagrees with the calibration. A single keypoint outside
// the image (beyond a margin) is only marked missing and counted: the view keeps its other
// keypoints.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>

#include "capture/calibration.h"
#include "capture/keypoint_frame.h"
#include "ik/keypoint_layout.h"

namespace mocap {

namespace pb {
class Keypoints2D;
}

enum class DropReason {
  kMalformed,      // bytes that are not a Keypoints2D message
  kUnknownCamera,  // camera name not in the rig
  kWrongLayout,    // layout name is not the configured layout
  kWrongSize,      // keypoint values not a multiple of 3 * layout size
  kBadValue,       // NaN, infinity or a negative confidence
  kImageSize,      // image size given and different from the calibration's
};
inline constexpr int kNumDropReasons = 6;
const char* DropReasonName(DropReason reason);

struct InputStats {
  uint64_t accepted = 0;
  std::array<uint64_t, kNumDropReasons> dropped = {};
  uint64_t keypoints_out_of_image = 0;  // keypoints marked missing, in accepted messages

  uint64_t total_dropped() const;
  uint64_t dropped_for(DropReason r) const { return dropped[static_cast<int>(r)]; }
};

// At most one line per interval; the lines suppressed in between are counted in the next.
// Time comes from the caller (deterministic in tests and replay).
class RateLimitedLog {
 public:
  using Sink = std::function<void(const std::string& line)>;
  // The default sink writes to stderr.
  explicit RateLimitedLog(Sink sink = nullptr, int64_t interval_ns = 1'000'000'000);
  void Log(int64_t now_ns, const std::string& line);
  uint64_t suppressed() const { return suppressed_; }

 private:
  Sink sink_;
  int64_t interval_ns_;
  int64_t last_ns_ = 0;
  bool logged_ = false;
  uint64_t suppressed_ = 0;
};

struct DecoderOptions {
  double out_of_image_margin_px = 2.0;  // keypoints further outside the image are missing
  RateLimitedLog::Sink log_sink;        // where drop lines go (default: stderr)
  int64_t log_interval_ns = 1'000'000'000;
};

// Turns detector messages into CameraFrame2D for one rig and layout.
class Keypoints2DDecoder {
 public:
  Keypoints2DDecoder(const Rig& rig, const KeypointLayout& layout, DecoderOptions options = {});
  ~Keypoints2DDecoder();
  Keypoints2DDecoder(const Keypoints2DDecoder&) = delete;
  Keypoints2DDecoder& operator=(const Keypoints2DDecoder&) = delete;

  // Parses serialized Keypoints2D bytes into `frame` (its buffers reused) and stamps it with
  // `arrival_time_ns`. Returns true when accepted; false when dropped (counted, logged at most
  // once a second); `frame` is then unspecified.
  bool Decode(const void* data, size_t size, int64_t arrival_time_ns, CameraFrame2D* frame);
  // The same for a message already parsed (session replay).
  bool FromMessage(const pb::Keypoints2D& message, int64_t arrival_time_ns, CameraFrame2D* frame);

  const InputStats& stats() const { return stats_; }
  const Rig& rig() const { return rig_; }
  const KeypointLayout& layout() const { return layout_; }

 private:
  bool Drop(DropReason reason, int64_t now_ns, const std::string& detail);

  const Rig& rig_;
  const KeypointLayout& layout_;
  DecoderOptions options_;
  InputStats stats_;
  RateLimitedLog log_;
  std::unique_ptr<pb::Keypoints2D> message_;  // reused between calls
};

// The detector message for a frame (camera named after rig.cameras[frame.camera]).
void ToMessage(const CameraFrame2D& frame, const Rig& rig, pb::Keypoints2D* message);
std::string SerializeKeypoints2D(const CameraFrame2D& frame, const Rig& rig);

}  // namespace mocap
