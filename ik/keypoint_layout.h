// 2D/3D keypoint layouts of common detectors: COCO-17, HALPE-26, BODY_25 (OpenPose).
#pragma once

#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace mocap {

struct KeypointLayout {
  std::string name;                              // "COCO_17", "HALPE_26", "BODY_25"
  std::vector<std::string> keypoints;            // snake_case names in detector order
  std::vector<std::pair<int, int>> left_right;   // mirrored pairs (left index, right index)

  int size() const { return static_cast<int>(keypoints.size()); }
  // Index of a keypoint by name, or -1.
  int Find(std::string_view keypoint) const;
  // The index of the mirror keypoint (itself for centre keypoints such as the nose).
  int Mirror(int index) const;
};

const KeypointLayout& Coco17();
const KeypointLayout& Halpe26();
const KeypointLayout& Body25();

// By name, case-insensitive, '-' and '_' optional ("HALPE_26", "halpe26", "body-25");
// nullptr when unknown.
const KeypointLayout* FindKeypointLayout(std::string_view name);
// The names FindKeypointLayout knows, for error messages and --help.
std::string KnownKeypointLayouts();

}  // namespace mocap
