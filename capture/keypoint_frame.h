// Plain keypoint data that flows through the capture stages: one camera's 2D detections
// (CameraFrame2D), the views of one instant grouped (FrameSet), and the triangulated 3D
// keypoints (KeypointFrame3D). No OpenCV, no protobuf: any module can include this.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "ik/keypoint_layout.h"
#include "ik/span.h"

namespace mocap {

// One detected keypoint in pixels. A missing keypoint has confidence 0 (OpenPose writes
// undetected keypoints as 0, 0, 0: that is "missing", never a point at the image origin).
struct Keypoint2D {
  float x = 0.0f;
  float y = 0.0f;
  float confidence = 0.0f;

  bool detected() const { return confidence > 0.0f; }
};

// What one camera saw at one instant: the people it detected, each a full set of layout
// keypoints, stored flat (person p's keypoints start at p * layout->size()) so a reused
// frame keeps its buffers and refilling it does not allocate.
struct CameraFrame2D {
  int camera = -1;              // index of the camera in the rig
  int64_t frame_number = -1;    // hardware-synced frame counter; -1 when unknown
  int64_t capture_time_ns = 0;  // exposure time on the rig's clock
  int64_t arrival_time_ns = 0;  // when it reached the receiver, on the receiver's clock
  const KeypointLayout* layout = nullptr;
  int num_people = 0;
  std::vector<Keypoint2D> keypoints;  // num_people * layout->size()
  std::vector<int32_t> track_ids;     // num_people; the detector's ids, 0 when unknown

  int num_keypoints() const { return layout ? layout->size() : 0; }
  // Sets the layout and the number of people; keypoints are left as they were (callers fill
  // them). Allocates only when the frame never held this many keypoints before.
  void Resize(const KeypointLayout* new_layout, int people) {
    layout = new_layout;
    num_people = people;
    keypoints.resize(static_cast<size_t>(people) * num_keypoints());
    track_ids.resize(people);
  }
  Span<Keypoint2D> person(int p) {
    return Span<Keypoint2D>(keypoints.data() + static_cast<size_t>(p) * num_keypoints(),
                            num_keypoints());
  }
  Span<const Keypoint2D> person(int p) const {
    return Span<const Keypoint2D>(keypoints.data() + static_cast<size_t>(p) * num_keypoints(),
                                  num_keypoints());
  }
};

// The views of one instant, one slot per rig camera; present[c] says whether camera c's
// frame arrived (views[c] is meaningless otherwise).
struct FrameSet {
  int64_t frame_number = -1;
  int64_t capture_time_ns = 0;   // mean capture time of the views present
  int64_t first_arrival_ns = 0;  // arrival of its first view
  int num_present = 0;
  std::vector<uint8_t> present;
  std::vector<CameraFrame2D> views;

  int num_cameras() const { return static_cast<int>(views.size()); }
  bool complete() const { return num_present == num_cameras(); }
};

// One triangulated keypoint.
struct Keypoint3D {
  Eigen::Vector3d position_m = Eigen::Vector3d::Zero();  // world frame, metres
  float reprojection_error_px = 0.0f;                    // mean over the views used
  float confidence = 0.0f;                               // 0 when not triangulated
  int num_views = 0;                                     // views used; 0 when not triangulated
  uint32_t view_mask = 0;                                // bit c set: camera c used

  bool valid() const { return num_views >= 2; }
};

// The 3D keypoints of one instant, in the layout of the 2D input.
struct KeypointFrame3D {
  int64_t frame_number = -1;
  int64_t capture_time_ns = 0;
  const KeypointLayout* layout = nullptr;
  std::vector<Keypoint3D> keypoints;
  std::vector<int> person_per_view;  // the person chosen in each view; -1: view not used

  int num_valid() const {
    int n = 0;
    for (const Keypoint3D& k : keypoints) n += k.valid();
    return n;
  }
};

}  // namespace mocap
