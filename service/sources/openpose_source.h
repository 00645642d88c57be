// OpenPose JSON folders (input.source: openpose): a take recorded by real detectors, one
// `<camera>_json` folder per camera (capture/openpose_json.h), played frame by frame at
// input.openpose.fps (or as fast as the pipeline takes them).
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "capture/calibration.h"
#include "capture/openpose_json.h"
#include "service/sources/source.h"

namespace mocap {

class OpenPoseSource : public Source {
 public:
  // Matches the folders to the rig's cameras; throws InputError naming input.openpose.dir.
  OpenPoseSource(const OpenPoseInputConfig& config, const Rig& rig, const KeypointLayout& layout);
  void Run(const SourceContext& ctx) override;
  double fps() const override { return config_.fps; }
  std::vector<std::string> cameras() const override { return rig_.Names(); }
  bool lossless() const override { return !config_.realtime; }
  std::string name() const override { return "openpose"; }

 private:
  OpenPoseInputConfig config_;
  const Rig rig_;  // a copy: the caller's may move
  std::unique_ptr<OpenPoseFolders> folders_;
};

}  // namespace mocap
