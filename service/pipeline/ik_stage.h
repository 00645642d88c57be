// The IK stage of the daemon: ik/IkSolver behind a small interface, so the rest of the
// service never includes the solver's header (or Ceres) and options come from the config.
#pragma once

#include <Eigen/Core>
#include <memory>
#include <string>
#include <vector>

#include "ik/keypoint_map.h"
#include "ik/skeleton.h"
#include "ik/span.h"
#include "service/config.h"

namespace mocap {

struct IkStageResult {
  bool ok = false;           // a pose was solved this frame (fully or partially)
  bool partial = false;      // fitted to fewer keypoints than a full solve needs, or without a
                             // torso to initialise from: see IkStage::joint_confidence()
  bool initialised = false;  // solved from scratch (first frame, or after tracking was lost)
  double cost = 0;
  double rms_error_m = 0;
  int keypoints_used = 0;
  int outliers = 0;         // keypoints dropped as outliers (IkConfig::outlier_m)
  const char* status = "";  // the solver's status name
};

// Bone lengths fitted to one subject (IkStage::FitBoneScales).
struct BoneFit {
  bool ok = false;  // false: too few frames tracked, or the fit did not converge
  int frames_used = 0;
  double rms_error_m = 0;          // over the frames used, after the fit
  std::vector<double> bone_scale;  // per joint (1 where not fitted)
};

class IkStage {
 public:
  // Throws InputError naming the ik.* field or the skeleton when the solver cannot be built.
  // `rest_channels`: the skeleton's rest pose (all channels; empty: zero rotations).
  IkStage(const Skeleton& skeleton, const KeypointMap& map, const IkConfig& config,
          Span<const double> rest_channels = {});
  ~IkStage();

  // keypoints_m / weights: one per layout keypoint (weight 0: missing). Writes every channel.
  IkStageResult Solve(Span<const Eigen::Vector3d> keypoints_m, Span<const double> weights,
                      Span<double> channels_out);
  void Reset();
  // Per joint, of the last Solve: 1 where the keypoints constrained the joint, low (0.1) where
  // only the prior held it (partial fits), 0 when no pose was solved. See IkSolver.
  Span<const double> joint_confidence() const;

  // Fits bone lengths to frames of keypoints (frame-major, as Solve takes them) on a solver of
  // its own: safe to call from another thread while this stage solves.
  BoneFit FitBoneScales(Span<const Eigen::Vector3d> keypoints_m, Span<const double> weights) const;
  // Solves from the next frame on with these bone scales (a FitBoneScales result).
  void SetBoneScales(Span<const double> bone_scale);
  // The skeleton with the bone scales in use.
  Skeleton ScaledSkeleton() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace mocap
