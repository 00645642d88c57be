// Triangulation of one subject's 2D keypoints seen by several calibrated cameras.
//
// Per frame: each camera's keypoints are undistorted in one OpenCV call (all people of the
// view at once, with as many fixed-point iterations as that camera's lens needs for
// `undistort_tolerance_px`) into normalised image coordinates. Per keypoint, the views whose
// confidence reaches `min_confidence` give two DLT rows each (x * P3 - P1, y * P3 - P2 with
// P = [R | t], scaled by the confidence when `weight_by_confidence`); the point is the right
// singular vector of the smallest singular value of the stacked rows (SolveDltNormal).
// Reprojection errors are measured in the undistorted image, in pixels (normalised-plane
// distance times the mean focal length).
//
// Outlier views are rejected per keypoint, never whole frames: when the worst view's error
// exceeds `max_reprojection_error_px`, the point is solved without each view in turn (one bad
// view); when no single removal fits, every pair of views is a hypothesis scored by how many
// views agree with it (consensus, as in RANSAC), preferring hypotheses within
// `max_keypoint_jump_m` of the keypoint's position in the previous frame; the winner is refit
// on its agreeing views. A point needs `min_views` agreeing views, else it is not triangulated.
//
// Several people in a view: the subject is the one nearest (median keypoint distance) to a
// reference pose: the previous frame's 3D keypoints while they are at most
// `previous_pose_max_age` frames old, else the keypoints triangulated from the views that see
// one person only, else the best hypothesis from the two views with the fewest people (each
// pairing triangulated and scored by how well the other views agree; among equally
// consistent ones, the one nearest the centre of the rig). A view whose nearest person is
// more than `person_max_distance_px` away is not used.
//
// Output confidence: mean confidence of the views used times min(1, (views used - 1) / 2), so
// a two-view point counts half as much as one seen by three or more.
//
// Not thread-safe; Triangulate() does not allocate once its buffers have seen the largest
// number of people per view.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "capture/calibration.h"
#include "capture/keypoint_frame.h"
#include "ik/keypoint_layout.h"

namespace mocap {

struct TriangulatorConfig {
  double min_confidence = 0.3;              // Pose2Sim's default likelihood threshold
  double max_reprojection_error_px = 15.0;  // Pose2Sim's default triangulation threshold
  int min_views = 2;
  bool weight_by_confidence = true;
  double max_keypoint_jump_m =
      0.5;  // per frame: the consensus prefers points this near the last one
  double person_max_distance_px = 150.0;
  int previous_pose_max_age = 5;  // frames
  double undistort_tolerance_px = 0.01;

  // Throws InputError (source "triangulation") naming the bad field.
  void Check() const;
};

struct TriangulationStats {
  uint64_t frames = 0;
  uint64_t keypoints_triangulated = 0;
  uint64_t keypoints_failed = 0;  // seen by >= min_views views but never consistent
  uint64_t keypoints_unseen = 0;  // fewer than min_views confident views
  uint64_t views_rejected = 0;    // (keypoint, view) pairs dropped as outliers
  uint64_t person_by_previous_pose = 0;
  uint64_t person_by_single_views = 0;
  uint64_t person_by_hypothesis = 0;
  uint64_t views_without_subject = 0;  // multi-person views where nobody matched
};

// The homogeneous DLT solution from the rows' normal matrix M = A^T A: the right singular
// vector of A's smallest singular value (M's eigenvector of the smallest eigenvalue), found by
// power iteration on M's adjugate (a 4x4 cofactor matrix and three products: several times
// faster than Eigen's eigensolver, which remains the fallback for degenerate systems) and
// dehomogenised. False for a point at infinity.
bool SolveDltNormal(const Eigen::Matrix4d& normal, Eigen::Vector3d* point);

class Triangulator {
 public:
  // Calls config.Check(); the rig must have at most 32 cameras.
  Triangulator(const Rig& rig, const KeypointLayout& layout, const TriangulatorConfig& config = {});

  // Triangulates the set's views (one per rig camera, in rig order). Remembers the result as
  // the previous pose for the next call.
  void Triangulate(const FrameSet& set, KeypointFrame3D* out);
  // Forgets the previous pose (e.g. after a seek in replay).
  void Reset();

  const TriangulationStats& stats() const { return stats_; }
  const TriangulatorConfig& config() const { return config_; }

 private:
  struct View {
    Eigen::Matrix<double, 3, 4> P;  // [R | t]: normalised camera of cam_from_world
    double focal_px = 1.0;
    int undistort_iterations = kUndistortIterations;
  };

  void Undistort(const FrameSet& set);
  void ChoosePeople(const FrameSet& set);
  bool ReferenceFromHypotheses(const FrameSet& set);
  // Median pixel distance between a person's keypoints and the reference's projections.
  double PersonDistancePx(const FrameSet& set, int camera, int person,
                          const KeypointFrame3D& reference) const;
  int NearestPerson(const FrameSet& set, int camera, const KeypointFrame3D& reference,
                    double* distance) const;
  // Triangulates every keypoint with the views of `person` (per camera; -1 unused).
  void TriangulateAll(const FrameSet& set, const std::vector<int>& person, bool count_stats,
                      KeypointFrame3D* out);
  bool SolveKeypoint(int k, const FrameSet& set, const std::vector<int>& person, bool count_stats,
                     const Keypoint3D* prior, Keypoint3D* out);

  const Rig& rig_;
  const KeypointLayout& layout_;
  TriangulatorConfig config_;
  std::vector<View> views_;
  Eigen::Vector3d rig_centre_ = Eigen::Vector3d::Zero();
  TriangulationStats stats_;

  // Per-frame buffers.
  std::vector<std::vector<Eigen::Vector2d>> pixels_;      // per camera: all people's keypoints
  std::vector<std::vector<Eigen::Vector2d>> normalized_;  // undistorted, same layout
  std::vector<int> person_;
  std::vector<int> hypothesis_person_;
  std::vector<Eigen::Matrix4d> normal_;  // per view of one keypoint: its DLT normal matrix
  std::vector<int> active_;
  std::vector<Eigen::Vector2d> observed_;
  std::vector<double> error2_;
  mutable std::vector<double> scratch_;
  KeypointFrame3D reference_;
  KeypointFrame3D hypothesis_;
  KeypointFrame3D previous_;
  int previous_age_ = -1;  // frames since `previous_` was computed; -1: none
};

}  // namespace mocap
