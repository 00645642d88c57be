// Synthetic keypoints from motion and joint-position errors: what IK tests, benchmarks and
// `mocap ik eval` measure the solver with.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "ik/bvh.h"
#include "ik/ik_solver.h"
#include "ik/keypoint_map.h"

namespace mocap {

struct SyntheticKeypointOptions {
  double noise_m = 0.0;           // std of isotropic Gaussian noise per axis, metres
  double missing_fraction = 0.0;  // chance that a keypoint is missing (weight 0, point NaN)
  uint32_t seed = 1;
};

// Keypoints of every frame (FK + KeypointsFromPose, world metres), frame-major: frame f's at
// [f * map size, (f + 1) * map size); weights alike (1 present, 0 missing or unbound).
// Deterministic for a seed.
void SynthesizeKeypoints(const Skeleton& skeleton, const Motion& motion, const KeypointMap& map,
                         const SyntheticKeypointOptions& options,
                         std::vector<Eigen::Vector3d>* keypoints_m, std::vector<double>* weights);

// Mean distance between the joints (End Sites excluded) of two poses of skeletons with the
// same hierarchy, over the joints at or below `from_joint`, in the skeletons' unit.
double MeanJointError(const Skeleton& a, const double* channels_a, const Skeleton& b,
                      const double* channels_b, int from_joint = 0);

// The q-quantile (0..1, linear between order statistics) of `values`; 0 when empty.
double Quantile(std::vector<double> values, double q);

// One clip solved frame by frame from synthetic keypoints, against its own motion.
struct IkEvaluation {
  int frames = 0;
  int ok_frames = 0;           // status kOk
  int initialised_frames = 0;  // (re-)initialised rather than warm-started
  double mpjpe_mean_m = 0, mpjpe_p95_m = 0, mpjpe_max_m = 0;  // joints below the free root
  double rms_mean_m = 0;                                      // keypoint fit, kOk frames
  std::vector<double> solve_time_s;                           // per frame
  double mean_iterations = 0;
};

// Plays the motion in order through a fresh IkSolver (reference channels: the first
// frame's, so joints the IK does not solve hold the file's values).
IkEvaluation EvaluateIk(const Bvh& bvh, const KeypointMap& map, const IkOptions& options,
                        const SyntheticKeypointOptions& synthetic);

}  // namespace mocap
