// Recorded sessions streamed back through the pipeline (input.source: replay, `mocap replay`):
// the camera frames of one or more session files (rotated parts in order), each at its
// recorded arrival time, which becomes the pipeline clock again, so frame assembly, the
// triangulation, the IK and the filter see exactly what they saw when it was recorded.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "capture/calibration.h"
#include "capture/session.h"
#include "mocap.pb.h"
#include "service/sources/source.h"

namespace mocap {

class ReplaySource : public Source {
 public:
  // Reads the first file's header; `rig` and `layout` (from that header) outlive the source.
  ReplaySource(const ReplayInputConfig& config, const Rig& rig, const KeypointLayout& layout,
               double fps);
  void Run(const SourceContext& ctx) override;
  double fps() const override { return fps_; }
  // The pipeline clock is the recorded one, whatever the playback speed.
  double output_rate_hz() const override { return config_.fast ? fps_ : fps_ * config_.speed; }
  std::vector<std::string> cameras() const override { return rig_.Names(); }
  // --fast replays lose nothing: the reader waits for the pipeline.
  bool lossless() const override { return config_.fast; }
  bool wall_clock() const override { return false; }
  std::string name() const override { return "replay"; }

 private:
  ReplayInputConfig config_;
  const Rig rig_;  // a copy: the caller's may move
  const KeypointLayout& layout_;
  double fps_;
};

// Compares a replay's output frames, in order, with the outputs recorded in the session
// files (canonical bytes, CanonicalFrameBytes). Used on the processing thread.
class ReplayVerifier {
 public:
  explicit ReplayVerifier(std::vector<std::string> files);
  ~ReplayVerifier();
  void Check(const pb::Frame& frame);
  // After the replay: recorded outputs that were not reproduced (counted as mismatches).
  void Finish();
  uint64_t compared() const { return compared_; }
  uint64_t matched() const { return matched_; }
  uint64_t mismatched() const { return mismatched_; }
  uint64_t extra() const { return extra_; }      // produced with nothing recorded to compare
  uint64_t missing() const { return missing_; }  // recorded but not produced
  uint64_t first_mismatch_sequence() const { return first_mismatch_sequence_; }
  // What differs in the first mismatch, field by field ("" when none).
  const std::string& first_difference() const { return first_difference_; }
  // A corrupt record ends the recorded outputs (the source, reading the same file, stops there
  // and reports it): what the reader said ("" when none).
  const std::string& error() const { return error_; }
  bool ok() const {
    return compared_ > 0 && mismatched_ == 0 && missing_ == 0 && extra_ == 0 && error_.empty();
  }

 private:
  bool NextRecorded(std::string* bytes);

  std::vector<std::string> files_;
  size_t file_ = 0;
  std::unique_ptr<SessionReader> reader_;
  std::unique_ptr<pb::SessionRecord> record_;
  std::unique_ptr<pb::Frame> scratch_;
  std::string produced_, recorded_;
  uint64_t compared_ = 0, matched_ = 0, mismatched_ = 0, extra_ = 0, missing_ = 0;
  uint64_t first_mismatch_sequence_ = 0;
  std::string first_difference_;
  std::string error_;
};

// What a session's first file says about the recording daemon.
struct SessionSetup {
  SessionHeader header;
  std::string config_yaml;  // the config record ("" when the file has none)
};
// Throws InputError naming the file.
SessionSetup ReadSessionSetup(const std::string& path);

}  // namespace mocap
