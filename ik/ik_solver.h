// Inverse kinematics: 3D keypoints (metres) -> the skeleton's channels, frame by frame.
//
// Each frame solves, by Levenberg-Marquardt (Ceres), for the free root's translation and the
// local rotation of every joint that moves a bound keypoint:
//   minimise  sum_k w_k rho(|p_k(pose) - y_k|^2) + prior_weight * sum_j |Log(R_prev_j^T R_j)|^2
// where p_k is keypoint k on the skeleton (KeypointMap: joint + offset), y_k the measured
// point, w_k = map weight * input weight and rho a robust kernel with its scale in metres.
// Rotations are solved as increments on the warm start (R = R_prev * Exp(delta)), so there
// is no gimbal lock in the solve; Euler angles appear only in the output, chosen nearest the
// previous output so no channel jumps by 360 degrees.
//
// The free root is the joint nearest above the first branching joint (or that joint) with
// position channels (the shared skeleton: Hips; joint_Root above it keeps its reference
// channels). Joints above it, joints without rotation channels and joints that move no
// bound keypoint (e.g. hands without finger points) keep their current rotation.
//
// The first frame, and the first after Reset() or after tracking fails, is initialised by a
// rigid fit of the torso keypoints (hips, mid-hip, neck, shoulders' midpoint) to the
// reference pose, then by aligning each joint toward its keypoints top-down, so any world
// (Y-up, Z-up) and any starting place work.
//
// A frame with fewer than min_keypoints usable keypoints, or with no torso to initialise
// from (a performer entering the volume, half of them seen), but at least
// partial_min_keypoints, gets a partial fit (kPartial): from the warm start when there is
// one, else from the reference pose with the root placed by what the keypoints allow (a rigid
// fit of three or more torso points, else the reference orientation moved onto the keypoints'
// centroid). The prior holds every joint the keypoints leave free at its start, and
// joint_confidence() marks it kUnconstrainedJointConfidence. A partial fit from the reference
// pose is a weak start: later partial fits go on from it with the initialisation's weak prior
// (and start over from the reference pose once three torso points can turn a root that was
// only moved), and the next frame with a torso is initialised afresh.
#pragma once

#include <Eigen/Core>
#include <memory>
#include <string>
#include <vector>

#include "ik/fk.h"
#include "ik/keypoint_map.h"
#include "ik/skeleton.h"
#include "ik/span.h"

namespace mocap {

struct IkOptions {
  enum class Loss { kSquared, kHuber, kCauchy };
  Loss loss = Loss::kHuber;
  double robust_scale_m = 0.03;  // where the robust kernel turns from quadratic, metres
  // Cost of a rotation away from the previous frame, in m^2 per rad^2 (the keypoint terms
  // are squared metres). As a MAP estimate it is the keypoint noise variance over the
  // per-frame motion variance: (1-2 cm)^2 / (0.1-0.2 rad)^2 ~ 1e-2 for triangulated
  // keypoints at 30 fps; use ~1e-4 for (nearly) noiseless keypoints, where a strong prior
  // only adds lag.
  double prior_weight = 1e-2;
  // Cost of a joint's twist about its bone away from the reference pose's, m^2 per rad^2, on
  // joints with one child: where the keypoints leave that twist free (a bone with keypoints
  // at both ends and a 3-DOF joint below) it would drift; this keeps it where the rest pose
  // (SetReferenceChannels) has it, so the angles look like a body's. 0 (off) by default: it
  // biases the fit where the reference twist is far from the subject's (with the zero pose as
  // reference); the daemon and `mocap process` set it with the skeleton file's rest pose.
  double twist_prior_weight = 0;
  int max_iterations = 20;          // per tracked frame
  int init_max_iterations = 100;    // on (re-)initialisation
  double init_prior_factor = 1e-2;  // prior_weight is scaled by this on initialisation
  double function_tolerance = 1e-5;
  double parameter_tolerance = 1e-8;
  int min_keypoints = 6;  // fewer usable keypoints: a partial fit, or kTooFewKeypoints
  // Fewer usable keypoints than this: kTooFewKeypoints (the previous output held). From here
  // to min_keypoints, and with no torso to initialise from: kPartial. 0: no partial fits.
  int partial_min_keypoints = 2;
  double max_rms_error_m = 0.10;  // above this after a solve: re-initialise, then kNoConvergence
  // A solve that ends above max_rms_error_m drops the keypoints farther than this (and than
  // three times the frame's median distance) from the solved skeleton and solves again from
  // the same start, in up to three rounds, while at most half the keypoints go and
  // min_keypoints remain: a limb triangulated onto someone else (two of four views on the
  // wrong person) costs that limb's keypoints, not the frame. 0: off.
  double outlier_m = 0.15;

  // Throws InputError (source "ik options") naming the field that is out of range.
  void Check() const;
};

enum class IkStatus {
  kOk,
  kTooFewKeypoints,  // fewer than partial_min_keypoints usable (partial fits off: fewer than
                     // min_keypoints, or no torso to initialise from)
  kInvalidInput,     // a negative or non-finite weight
  kNoConvergence,    // the solve failed or ended above max_rms_error_m
  kPartial,          // a pose fitted to the keypoints there are; see joint_confidence()
};
const char* IkStatusName(IkStatus status);
// True when the status comes with a solved pose (kOk, kPartial).
inline bool IkSolved(IkStatus status) {
  return status == IkStatus::kOk || status == IkStatus::kPartial;
}

// joint_confidence() of a joint whose rotation no keypoint of the frame constrains (held at
// its warm start or reference pose by the prior).
constexpr double kUnconstrainedJointConfidence = 0.1;

struct IkResult {
  IkStatus status = IkStatus::kOk;
  double rms_error_m = 0;  // RMS distance of the used keypoints to the solved skeleton's
  int iterations = 0;      // Levenberg-Marquardt steps, all solves of this frame together
  int keypoints_used = 0;
  double cost = 0;           // final Ceres cost
  bool initialised = false;  // this frame was (re-)initialised rather than warm-started
  int outliers = 0;          // keypoints dropped as outliers (IkOptions::outlier_m)
};

struct BoneScaleOptions {
  int max_frames = 60;    // at most this many frames, evenly spread over those given
  bool symmetric = true;  // left and right bones (names differing by L/R) share a scale
  // Pull of each bone scale toward 1, in m^2 per unit scale, per frame used.
  double scale_prior_weight = 1e-3;
  // Pull of each frame's joint rotations toward their tracked values (m^2 per rad^2): weak,
  // since those were tracked with the unfitted skeleton.
  double pose_prior_weight = 1e-5;
  double min_scale = 0.5, max_scale = 2.0;
  int max_iterations = 50;

  void Check() const;
};

struct BoneScaleResult {
  IkStatus status = IkStatus::kOk;  // kTooFewKeypoints when fewer than 3 frames track
  int frames_used = 0;
  double rms_error_m = 0;          // over the frames used, after the fit
  std::vector<double> bone_scale;  // per joint: the scale of its offset (1 if not fitted)
};

class IkSolver {
 public:
  // `map` must be parsed for `skeleton`. Throws InputError when the skeleton has no joint
  // with position channels on its top chain (no free root) and when options fail Check().
  IkSolver(const Skeleton& skeleton, const KeypointMap& map, IkOptions options = {});
  ~IkSolver();
  IkSolver(IkSolver&&) noexcept;
  IkSolver& operator=(IkSolver&&) noexcept;

  // keypoints_m: one per layout keypoint, world metres; weights: one per keypoint, >= 0
  // (a keypoint with weight 0, or a non-finite point, is missing). Writes every channel of
  // the skeleton into channels_out (file units and degrees, BVH channel order). When the
  // status is kTooFewKeypoints or kInvalidInput the previous output is written again (the
  // reference channels before any). Never throws for bad values; the span sizes are checked
  // (MOCAP_CHECK). Steady state does not allocate in this class (Ceres allocates per solve).
  IkResult Solve(Span<const Eigen::Vector3d> keypoints_m, Span<const double> weights,
                 Span<double> channels_out);

  // The last solved pose: local rotations (sign-continuous from frame to frame) and
  // translations, file units.
  const LocalPose& pose() const;
  // Per joint, of the last Solve: 1 where the frame's keypoints constrain the joint's rotation,
  // kUnconstrainedJointConfidence where the prior alone holds it, 0 for every joint when no
  // pose was solved (kTooFewKeypoints, kInvalidInput, kNoConvergence). A solved joint is
  // constrained when a keypoint that orients it (on its nearest descendants bearing keypoints,
  // or off its own origin) was used; the free root when the torso could be fitted as on
  // initialisation (three non-collinear of: hips, mid-hip, neck, the shoulders' midpoint);
  // joints the solver does not rotate take their parent's value, joints above the free root 1
  // (they are the reference's).
  const std::vector<double>& joint_confidence() const;
  // Tracking lost: the next Solve initialises from scratch (Euler output stays continuous).
  void Reset();

  // Values of the channels the solver does not solve: the channels of joints above the free
  // root, position channels below it. Defaults: rotations 0, positions the joint's offset.
  void SetReferenceChannels(Span<const double> channels);

  // Fits bone lengths to the subject from frames of keypoints (frame-major: frame f's
  // keypoints at [f * layout size, (f + 1) * layout size), weights alike): tracks the frames,
  // then solves their poses and the bone scales together, regularised toward 1. Later solves
  // use the scaled skeleton; the solver is Reset().
  BoneScaleResult CalibrateBoneScales(Span<const Eigen::Vector3d> keypoints_m,
                                        Span<const double> weights,
                                        const BoneScaleOptions& options = {});
  // Bone scales found by another solver's CalibrateBoneScales (per joint, as bone_scale()),
  // used from the next Solve on. The tracked pose stays the warm start.
  void SetBoneScales(Span<const double> bone_scale);
  // Per joint (1 where not fitted), and the skeleton with its offsets scaled accordingly.
  const std::vector<double>& bone_scale() const;
  Skeleton ScaledSkeleton() const;

  int root_joint() const;  // the free root
  const Skeleton& skeleton() const;
  const IkOptions& options() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace mocap
