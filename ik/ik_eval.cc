#include "ik/ik_eval.h"

#include <limits>
#include <random>

#include "ik/fk.h"
#include "ik/input_error.h"

namespace mocap {

void SynthesizeKeypoints(const Skeleton& skeleton, const Motion& motion, const KeypointMap& map,
                         const SyntheticKeypointOptions& options,
                         std::vector<Eigen::Vector3d>* keypoints_m, std::vector<double>* weights) {
  MOCAP_CHECK(motion.num_channels == skeleton.num_channels());
  const size_t n = map.bindings.size();
  keypoints_m->resize(n * motion.num_frames);
  weights->resize(n * motion.num_frames);
  std::mt19937 rng(options.seed);
  std::normal_distribution<double> noise(0.0, 1.0);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  WorldPose world;
  std::vector<Eigen::Vector3d> frame;
  for (int f = 0; f < motion.num_frames; ++f) {
    ForwardKinematics(skeleton, motion.frame(f), &world);
    KeypointsFromPose(map, world, &frame);
    for (size_t k = 0; k < n; ++k) {
      // Draw the same numbers whether or not a keypoint is kept, so the noise of one
      // keypoint does not depend on the others' fate.
      const Eigen::Vector3d e(noise(rng), noise(rng), noise(rng));
      const bool missing = uniform(rng) < options.missing_fraction;
      const size_t i = f * n + k;
      if (!map.bindings[k].bound() || missing) {
        (*keypoints_m)[i].setConstant(std::numeric_limits<double>::quiet_NaN());
        (*weights)[i] = 0.0;
      } else {
        (*keypoints_m)[i] = frame[k] + options.noise_m * e;
        (*weights)[i] = 1.0;
      }
    }
  }
}

double MeanJointError(const Skeleton& a, const double* channels_a, const Skeleton& b,
                      const double* channels_b, int from_joint) {
  MOCAP_CHECK(a.num_joints() == b.num_joints());
  thread_local WorldPose wa, wb;
  ForwardKinematics(a, channels_a, &wa);
  ForwardKinematics(b, channels_b, &wb);
  double sum = 0;
  int count = 0;
  for (int j = 0; j < a.num_joints(); ++j) {
    if (a.is_end_site(j) || !a.IsAncestorOrSelf(from_joint, j)) continue;
    sum += (wa.position[j] - wb.position[j]).norm();
    ++count;
  }
  return count ? sum / count : 0.0;
}

}  // namespace mocap
