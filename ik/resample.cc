#include "ik/resample.h"

#include <cmath>

#include "ik/fk.h"
#include "ik/input_error.h"

namespace mocap {

Motion ResampleMotion(const Skeleton& skeleton, const Motion& motion, double fps) {
  if (!(fps > 0.0) || !std::isfinite(fps))
    throw InputError("resample", "fps: must be a finite number > 0");
  if (motion.num_frames < 1) throw InputError("resample", "the motion has no frames");
  const double in_dt = motion.frame_time_s;
  const double duration_s = (motion.num_frames - 1) * in_dt;
  Motion out;
  out.frame_time_s = 1.0 / fps;
  out.num_channels = motion.num_channels;
  // A small tolerance so that a duration that is a whole number of output frames keeps its
  // last frame despite rounding (BVH files round the frame time: 0.0333333).
  out.num_frames = 1 + static_cast<int>(std::floor(duration_s * fps + 1e-3));
  out.values.resize(static_cast<size_t>(out.num_frames) * out.num_channels);
  LocalPose a, b, mixed;
  mixed.Resize(skeleton.num_joints());
  for (int t = 0; t < out.num_frames; ++t) {
    const double x = t * out.frame_time_s / in_dt;  // position in input frames
    const int i = std::min(static_cast<int>(std::floor(x + 1e-9)), motion.num_frames - 1);
    const int j = std::min(i + 1, motion.num_frames - 1);
    const double w = std::clamp(x - i, 0.0, 1.0);
    double* dst = out.frame(t);
    const double* previous = t > 0 ? out.frame(t - 1) : motion.frame(0);
    if (w < 1e-9 || i == j) {
      std::copy(motion.frame(i), motion.frame(i) + motion.num_channels, dst);  // on a frame
      continue;
    }
    LocalPoseFromChannels(skeleton, motion.frame(i), &a);
    LocalPoseFromChannels(skeleton, motion.frame(j), &b);
    for (int joint = 0; joint < skeleton.num_joints(); ++joint) {
      mixed.translation[joint] = (1.0 - w) * a.translation[joint] + w * b.translation[joint];
      mixed.rotation[joint] = a.rotation[joint].slerp(w, b.rotation[joint]);
    }
    ChannelsFromLocalPose(skeleton, mixed, previous, dst);
  }
  return out;
}

}  // namespace mocap
