// OpenPose JSON keypoint files: one file per frame per camera,
//   {"version": 1.3, "people": [{"person_id": [-1], "pose_keypoints_2d": [x, y, c, ...], ...}]}
// with undetected keypoints written as 0, 0, 0 (read as missing, confidence 0).
//
// Folders laid out as Pose2Sim expects them: one `<camera>_json` folder per camera, holding
// files whose frame number is the last run of digits in the name (OpenPose's
// `<video>_000000000042_keypoints.json`, Pose2Sim's demo `cam01.0042.json`).
#pragma once

#include <cstdint>
#include <map>
#include <string>
#include <string_view>
#include <vector>

#include "capture/calibration.h"
#include "capture/keypoint_frame.h"
#include "ik/keypoint_layout.h"

namespace mocap {

// Parses one file's people into `frame` (people, keypoints, track ids; the other fields are
// left alone). Throws InputError naming the source and field: not JSON, no `people` list,
// a person whose pose_keypoints_2d is not 3 * layout.size() finite numbers.
void ParseOpenPoseJson(std::string_view text, const std::string& source,
                       const KeypointLayout& layout, CameraFrame2D* frame);
void ReadOpenPoseJson(const std::string& path, const KeypointLayout& layout, CameraFrame2D* frame);

// OpenPose JSON text for a frame (missing keypoints written as 0, 0, 0).
std::string FormatOpenPoseJson(const CameraFrame2D& frame);
void WriteOpenPoseJson(const std::string& path, const CameraFrame2D& frame);

// The last run of digits in a file name without its extension ("cam01_000042_keypoints.json"
// -> 42, "cam01.0042.json" -> 42); -1 when it has none.
int64_t FrameNumberFromFileName(std::string_view file_name);

// The file name OpenPose would write: "<camera>_<frame, 12 digits>_keypoints.json".
std::string OpenPoseFileName(const std::string& camera, int64_t frame_number);

// A Pose2Sim-style folder of per-camera JSON folders, matched to a rig's cameras.
class OpenPoseFolders {
 public:
  // Finds the `*_json` folders under `root`. A folder matches a camera when its name without
  // "_json" equals the camera's name, ignoring case, '_' and '-' ("cam01_json" is camera
  // "cam_01"). When not every camera finds its folder that way but the counts agree, folders
  // in sorted order pair with cameras in calibration order (what Pose2Sim does). Throws
  // InputError naming `root` otherwise, or when two files of one camera have one frame number.
  OpenPoseFolders(const std::string& root, const Rig& rig, const KeypointLayout& layout);

  int num_cameras() const { return static_cast<int>(folders_.size()); }
  const std::string& folder(int camera) const { return folders_[camera]; }
  bool matched_by_name() const { return matched_by_name_; }
  // Every frame number any camera has, ascending.
  const std::vector<int64_t>& frame_numbers() const { return frame_numbers_; }
  // True when `camera` has a file for `frame_number`.
  bool Has(int camera, int64_t frame_number) const;
  // Reads camera `camera`'s file for `frame_number` into `frame` (camera, frame number and
  // layout set; times left alone). False when there is no such file; throws InputError for a
  // malformed one.
  bool Read(int camera, int64_t frame_number, CameraFrame2D* frame) const;

 private:
  const KeypointLayout& layout_;
  std::vector<std::string> folders_;                   // per rig camera
  std::vector<std::map<int64_t, std::string>> files_;  // per camera: frame -> path
  std::vector<int64_t> frame_numbers_;
  bool matched_by_name_ = true;
};

}  // namespace mocap
