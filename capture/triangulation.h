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
// faster than Eigen's eigensolver) and dehomogenised. Eigen's eigensolver answers instead when
// the iteration has not converged to 1 micrometre in those steps (M's two smallest eigenvalues
// close together: nearly parallel rays, large noise) or the system is degenerate. False for a
// point at infinity.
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

  // Several people (capture/people_tracker.h chooses who is who): Prepare() undistorts the
  // set's views once; then any number of the calls below read that set.
  void Prepare(const FrameSet& set);
  // How far person p of camera c lies from a 3D pose: the median, over the keypoints both
  // have, of the distance between the keypoint's ray and the pose's keypoint, measured at
  // the keypoint's depth (metres, so one gate fits a near and a far camera). Infinity when
  // fewer than `min_keypoints` compare.
  double PersonDistanceM(const FrameSet& set, int c, int p, const KeypointFrame3D& pose,
                         int min_keypoints = 3) const;
  // Median, over the keypoints both detections have, of the distance between the two rays
  // (metres): near 0 when person p of camera a and person q of camera b are one person.
  // Infinity when fewer than `min_keypoints` compare or the rays are parallel.
  double RayDistanceM(const FrameSet& set, int a, int p, int b, int q, int min_keypoints) const;
  // Triangulates one person given by its detection in each view (person[c]; -1: view not
  // used), with the per-keypoint outlier rejection of Triangulate(); `prior` (may be null):
  // that person's last keypoints, which the consensus prefers to stay near. Leaves the
  // previous pose of Triangulate() and the statistics alone.
  void TriangulatePerson(const FrameSet& set, const std::vector<int>& person,
                         const KeypointFrame3D* prior, KeypointFrame3D* out);

  const TriangulationStats& stats() const { return stats_; }
  const TriangulatorConfig& config() const { return config_; }
  const KeypointLayout& layout() const { return layout_; }
  const Rig& rig() const { return rig_; }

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
  // Either distance: pixels, or metres at each keypoint's depth.
  double PersonDistance(const FrameSet& set, int camera, int person, const KeypointFrame3D& pose,
                        bool metres, int min_keypoints) const;
  int NearestPerson(const FrameSet& set, int camera, const KeypointFrame3D& reference,
                    double* distance) const;
  // Triangulates every keypoint with the views of `person` (per camera; -1 unused).
  void TriangulateAll(const FrameSet& set, const std::vector<int>& person, bool count_stats,
                      const KeypointFrame3D* prior, KeypointFrame3D* out);
  bool SolveKeypoint(int k, const FrameSet& set, const std::vector<int>& person, bool count_stats,
                     const Keypoint3D* prior, Keypoint3D* out);

  // One keypoint's views live in slots 0..num_slots_-1 (the cameras that saw it confidently,
  // in rig order); a SlotMask has bit i for slot i. Camera indices appear only where a slot is
  // read (slot_camera_) and in the output's view_mask.
  using SlotMask = uint32_t;
  struct Fit {
    double worst_error2 = 0.0;  // largest squared pixel error among the mask's slots
    double fit_error2 = 0.0;    // sum of the squared errors of the mask's slots that fit
    SlotMask fits = 0;          // the mask's slots within max_reprojection_error_px
    int count = 0;              // how many
  };
  // Fills the slots of keypoint k; returns their number and the sum of their normal matrices.
  int CollectSlots(int k, const FrameSet& set, const std::vector<int>& person,
                   Eigen::Matrix4d* sum);
  // Squared pixel errors of point X in every slot (slot_error2_), and how the slots in `mask` fit.
  Fit FitPoint(const Eigen::Vector3d& X, SlotMask mask);
  bool SolveSlots(SlotMask mask, Eigen::Vector3d* X) const;
  bool NearPrior(const Eigen::Vector3d& X, const Keypoint3D* prior) const;
  // The three ways of choosing the views, tried in turn; each returns 0 when it finds none.
  SlotMask AllSlotsIfTheyFit(const Eigen::Matrix4d& sum);
  SlotMask LeaveOneSlotOut(const Eigen::Matrix4d& sum, const Keypoint3D* prior);
  SlotMask SlotsByConsensus(const Keypoint3D* prior);
  // The keypoint from point X and its chosen slots (slot_error2_ holds X's errors).
  void WriteKeypoint(int k, const FrameSet& set, const std::vector<int>& person, SlotMask chosen,
                     const Eigen::Vector3d& X, Keypoint3D* out) const;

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
  // Per slot of the keypoint being solved: camera, DLT normal matrix, undistorted observation,
  // squared pixel error of the last point fitted.
  int num_slots_ = 0;
  std::vector<int> slot_camera_;
  std::vector<Eigen::Matrix4d> slot_normal_;
  std::vector<Eigen::Vector2d> slot_observed_;
  std::vector<double> slot_error2_;
  mutable std::vector<double> scratch_;
  KeypointFrame3D reference_;
  KeypointFrame3D hypothesis_;
  KeypointFrame3D previous_;
  int previous_age_ = -1;  // frames since `previous_` was computed; -1: none
};

}  // namespace mocap
