// Synthetic keypoints from motion and joint-position errors: what IK tests, benchmarks and
// `mocap ik eval` measure the solver with.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

#include "ik/bvh.h"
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

}  // namespace mocap
