// The synthetic rig as a live source (input.source: synthetic): capture/SyntheticRig frames,
// each camera's view pushed at its simulated arrival time, paced in real time (or as fast as
// the pipeline takes them, with the simulated times as the pipeline clock).
#pragma once

#include <memory>
#include <queue>
#include <vector>

#include "capture/synthetic_rig.h"
#include "service/sources/source.h"

namespace mocap {

// The rig configuration the daemon builds from its config (tests build the same rig to get
// the ground truth). start_time_ns: capture time of frame 0 (rig clock).
SyntheticRigConfig MakeSyntheticRigConfig(const SyntheticInputConfig& config,
                                          int64_t start_time_ns);
// The rig of input.synthetic, with its subject bound to `keypoint_map_path`. Throws InputError.
std::unique_ptr<SyntheticRig> MakeSyntheticRig(const SyntheticInputConfig& config,
                                               const std::string& keypoint_map_path,
                                               int64_t start_time_ns);

class SyntheticSource : public Source {
 public:
  SyntheticSource(const SyntheticInputConfig& config, std::unique_ptr<SyntheticRig> rig);
  ~SyntheticSource() override;
  void Run(const SourceContext& ctx) override;
  // The next camera view in simulated arrival order (as Run delivers them, before pacing):
  // camera.arrival_time_ns is the simulated arrival, camera.capture_time_ns the rig's capture
  // time. Null once the clip (or max_frames) ended. Events come from `pool`; ground truth goes
  // to `recorder` when given. Run uses it; `mocap bench` drives it without a thread.
  std::unique_ptr<InputEvent> NextView(InputPool* pool, PipelineStatsCollector* stats,
                                       Recorder* recorder);
  double fps() const override {
    return (config_.realtime ? config_.speed : 1.0) / rig_->frame_time_s();
  }
  std::vector<std::string> cameras() const override { return rig_->rig().Names(); }
  bool lossless() const override { return !config_.realtime; }
  std::string name() const override { return "synthetic"; }
  const SyntheticRig& rig() const { return *rig_; }

 private:
  struct Stream;  // generation state: the rig's next frame, views waiting for their arrival

  SyntheticInputConfig config_;
  std::unique_ptr<SyntheticRig> rig_;
  std::unique_ptr<Stream> stream_;
};

}  // namespace mocap
