// Forward kinematics: channel values -> local transforms -> world transforms.
//
// parent_from_joint = [R_j | t_j]: x_in_parent = R_j * x_in_joint + t_j, where t_j is the
// joint's position channels if it has them and its OFFSET otherwise, and R_j the product of
// its rotation channels in listed order. world_from_joint = world_from_parent * parent_from_joint.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <vector>

#include "ik/skeleton.h"

namespace mocap {

using QuatVector = std::vector<Eigen::Quaterniond>;
using Vec3Vector = std::vector<Eigen::Vector3d>;

// parent_from_joint for every joint (End Sites: identity rotation, translation = offset).
struct LocalPose {
  Vec3Vector translation;
  QuatVector rotation;
  void Resize(int num_joints);
};

// world_from_joint for every joint: its origin and orientation in the world (file units).
struct WorldPose {
  Vec3Vector position;
  QuatVector orientation;
  void Resize(int num_joints);
};

// Buffers are resized only when their size is wrong, so a caller that reuses them does not
// allocate per frame.
void LocalPoseFromChannels(const Skeleton& skeleton, const double* channels, LocalPose* pose);

// Writes the pose back as channel values. Euler angles are chosen nearest the matching
// values of `near_channels` (e.g. the previous frame) so they never jump by 360 degrees;
// pass nullptr for the principal solution.
void ChannelsFromLocalPose(const Skeleton& skeleton, const LocalPose& pose,
                           const double* near_channels, double* channels);

void ForwardKinematics(const Skeleton& skeleton, const LocalPose& local, WorldPose* world);
void ForwardKinematics(const Skeleton& skeleton, const double* channels, WorldPose* world);

}  // namespace mocap
