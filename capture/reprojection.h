// How far 3D keypoints lie from what the cameras saw: the pixel distance between each point's
// projection and the detection of the same keypoint. It is the one accuracy figure a take
// without ground truth has (real footage: `mocap process`), and `mocap eval-pipeline` measures
// it on the synthetic rig beside the true error.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "capture/camera.h"
#include "capture/keypoint_frame.h"
#include "ik/span.h"

namespace mocap {

// The distances in a histogram (bins of kBinPx up to kBins * kBinPx; farther ones count in the
// last bin), so that takes of any length merge in fixed memory and the median is read between
// bin edges to well under a bin.
class ReprojectionHistogram {
 public:
  static constexpr double kBinPx = 0.05;
  static constexpr int kBins = 4000;  // 200 px

  // `points` and `detections` in layout order (one per keypoint of the layout); the keypoints in
  // `keypoints` that the detection holds (confidence > 0) and whose point is finite are counted.
  void Add(const Camera& camera, Span<const Eigen::Vector3d> points,
           Span<const Keypoint2D> detections, Span<const int> keypoints);
  void Merge(const ReprojectionHistogram& other);

  int64_t count() const { return count_; }
  // The median distance (px); 0 when nothing was counted.
  double Median() const;

 private:
  std::vector<int64_t> bins_;  // empty until the first count
  int64_t count_ = 0;
  std::vector<Eigen::Vector3d> points_;  // scratch: the counted keypoints' points
  std::vector<Eigen::Vector2d> pixels_;
  std::vector<int> counted_;
};

}  // namespace mocap
