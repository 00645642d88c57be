// A motion resampled to another frame rate: each joint's rotation interpolated on the sphere
// (slerp of its local quaternions), translations linearly; Euler angles written back nearest
// the previous output frame, so they stay continuous.
#pragma once

#include "ik/bvh.h"

namespace mocap {

// Frames at t = 0, 1/fps, 2/fps, ... up to the clip's last frame time ((n - 1) * frame_time).
// The same rate gives the same frames back. Throws InputError (source "resample") for fps <= 0
// or an empty motion.
Motion ResampleMotion(const Skeleton& skeleton, const Motion& motion, double fps);

}  // namespace mocap
