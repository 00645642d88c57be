#include "ik/fk.h"

#include "ik/rotation.h"

namespace mocap {

void LocalPose::Resize(int num_joints) {
  if (static_cast<int>(translation.size()) != num_joints) translation.resize(num_joints);
  if (static_cast<int>(rotation.size()) != num_joints) rotation.resize(num_joints);
}

void WorldPose::Resize(int num_joints) {
  if (static_cast<int>(position.size()) != num_joints) position.resize(num_joints);
  if (static_cast<int>(orientation.size()) != num_joints) orientation.resize(num_joints);
}

void LocalPoseFromChannels(const Skeleton& skeleton, const double* channels, LocalPose* pose) {
  pose->Resize(skeleton.num_joints());
  for (int j = 0; j < skeleton.num_joints(); ++j) {
    const JointChannels& layout = skeleton.channels(j);
    Eigen::Vector3d& t = pose->translation[j];
    if (layout.has_position()) {
      t = Eigen::Vector3d(channels[layout.position[0]], channels[layout.position[1]],
                          channels[layout.position[2]]);
    } else {
      t = skeleton.offset(j);
    }
    if (layout.has_rotation()) {
      const Eigen::Vector3d angles(channels[layout.rotation[0]], channels[layout.rotation[1]],
                                   channels[layout.rotation[2]]);
      pose->rotation[j] = QuatFromEuler(angles, layout.rotation_order);
    } else {
      pose->rotation[j] = Eigen::Quaterniond::Identity();
    }
  }
}

void ChannelsFromLocalPose(const Skeleton& skeleton, const LocalPose& pose,
                           const double* near_channels, double* channels) {
  for (int j = 0; j < skeleton.num_joints(); ++j) {
    const JointChannels& layout = skeleton.channels(j);
    if (layout.has_position()) {
      for (int a = 0; a < 3; ++a) channels[layout.position[a]] = pose.translation[j][a];
    }
    if (layout.has_rotation()) {
      Eigen::Vector3d angles;
      if (near_channels) {
        const Eigen::Vector3d near(near_channels[layout.rotation[0]], near_channels[layout.rotation[1]],
                                   near_channels[layout.rotation[2]]);
        angles = EulerFromQuatNear(pose.rotation[j], layout.rotation_order, near);
      } else {
        angles = EulerFromQuat(pose.rotation[j], layout.rotation_order);
      }
      for (int a = 0; a < 3; ++a) channels[layout.rotation[a]] = angles[a];
    }
  }
}

void ForwardKinematics(const Skeleton& skeleton, const LocalPose& local, WorldPose* world) {
  world->Resize(skeleton.num_joints());
  for (int j = 0; j < skeleton.num_joints(); ++j) {
    const int p = skeleton.parent(j);
    if (p < 0) {
      world->position[j] = local.translation[j];
      world->orientation[j] = local.rotation[j];
    } else {
      world->position[j] = world->position[p] + world->orientation[p] * local.translation[j];
      world->orientation[j] = world->orientation[p] * local.rotation[j];
    }
  }
}

void ForwardKinematics(const Skeleton& skeleton, const double* channels, WorldPose* world) {
  thread_local LocalPose local;
  LocalPoseFromChannels(skeleton, channels, &local);
  ForwardKinematics(skeleton, local, world);
}

}  // namespace mocap
