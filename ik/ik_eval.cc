#include "ik/ik_eval.h"

#include <algorithm>
#include <chrono>
#include <cmath>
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

double Quantile(std::vector<double> values, double q) {
  if (values.empty()) return 0.0;
  std::sort(values.begin(), values.end());
  const double position = std::clamp(q, 0.0, 1.0) * (values.size() - 1);
  const size_t below = static_cast<size_t>(std::floor(position));
  const size_t above = std::min(below + 1, values.size() - 1);
  return values[below] + (position - below) * (values[above] - values[below]);
}

IkEvaluation EvaluateIk(const Bvh& bvh, const KeypointMap& map, const IkOptions& options,
                        const SyntheticKeypointOptions& synthetic) {
  std::vector<Eigen::Vector3d> keypoints;
  std::vector<double> weights;
  SynthesizeKeypoints(bvh.skeleton, bvh.motion, map, synthetic, &keypoints, &weights);
  IkSolver solver(bvh.skeleton, map, options);
  if (bvh.motion.num_frames > 0) {
    solver.SetReferenceChannels(Span<const double>(bvh.motion.frame(0), bvh.motion.num_channels));
  }
  const size_t n = map.bindings.size();
  std::vector<double> out(bvh.skeleton.num_channels());
  std::vector<double> errors;
  IkEvaluation eval;
  eval.frames = bvh.motion.num_frames;
  double rms_sum = 0, iterations = 0;
  for (int f = 0; f < bvh.motion.num_frames; ++f) {
    const auto start = std::chrono::steady_clock::now();
    const IkResult r = solver.Solve(Span<const Eigen::Vector3d>(keypoints.data() + f * n, n),
                                    Span<const double>(weights.data() + f * n, n), out);
    eval.solve_time_s.push_back(
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
    iterations += r.iterations;
    eval.initialised_frames += r.initialised;
    if (r.status != IkStatus::kOk) continue;
    ++eval.ok_frames;
    rms_sum += r.rms_error_m;
    errors.push_back(MeanJointError(bvh.skeleton, out.data(), bvh.skeleton, bvh.motion.frame(f),
                                    solver.root_joint()) *
                     map.skeleton_unit_m);
  }
  if (!errors.empty()) {
    double sum = 0;
    for (double e : errors) sum += e;
    eval.mpjpe_mean_m = sum / errors.size();
    eval.mpjpe_p95_m = Quantile(errors, 0.95);
    eval.mpjpe_max_m = *std::max_element(errors.begin(), errors.end());
    eval.rms_mean_m = rms_sum / errors.size();
  }
  if (eval.frames) eval.mean_iterations = iterations / eval.frames;
  return eval;
}

}  // namespace mocap
