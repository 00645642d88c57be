// Which channels of a skeleton's frame the denoiser works on, and how they are encoded.
//
// The paper's features are the joint rotation channels with the root translation excluded.
// Here "root" is every channel the network does not see: the position channels of every
// joint, and the rotation of a placement root (a BVH root with a descendant that carries its
// own position channels, like the shared data's static `joint_Root` above `Hips`). Those go
// through a classical filter instead. Every other joint with rotation channels is a feature
// joint; its three angles, in listed order, form the "angle vector" of a frame.
#pragma once

#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "ik/rotation.h"
#include "ik/skeleton.h"

namespace mocap {

struct ChannelLayout {
  std::vector<int> joints;          // feature joints, depth-first (skeleton indices)
  std::vector<EulerOrder> orders;   // rotation order of each feature joint
  std::vector<int> angle_channels;  // frame index of angle a (3 per feature joint)
  std::vector<int> parent;          // feature index of each joint's nearest feature ancestor, or -1
  std::vector<int> subtree_end;     // feature joints [f, subtree_end[f]) are f and its descendants
  std::vector<int> root_channels;   // frame indices of every channel that is not an angle
  std::vector<bool> root_channel_is_angle;  // per root channel: rotation (degrees) or position
  std::vector<std::string> names;           // joint name per feature joint
  int num_channels = 0;                     // channels per frame of the skeleton

  // Throws InputError (source "skeleton") when the skeleton has no feature joint.
  static ChannelLayout FromSkeleton(const Skeleton& skeleton);

  int num_joints() const { return static_cast<int>(joints.size()); }
  int num_angles() const { return static_cast<int>(angle_channels.size()); }
  // "Name:ZXY,Name:ZXY,..." of the feature joints; models store it and refuse another.
  std::string Signature() const;

  // Frame channels -> angle vector (num_angles values) and back (root channels untouched).
  void AnglesFromFrame(const double* frame, double* angles) const;
  void AnglesToFrame(const double* angles, double* frame) const;
};

// How a window of angle vectors is presented to the network.
enum class Representation {
  kEuler,           // the raw channel degrees (the paper), wraps at +-180 included
  kEulerUnwrapped,  // degrees unwrapped along time within the window, last frame in (-180, 180]
  kRot6d,           // first two columns of each joint's rotation matrix (Zhou et al.)
};

std::string RepresentationName(Representation r);
std::optional<Representation> ParseRepresentation(std::string_view name);
// Features per frame for `num_joints` feature joints.
int FeatureWidth(Representation r, int num_joints);

// Encodes `frames` angle vectors (row-major, frames x num_angles, degrees) into features
// (frames x FeatureWidth, float).
void EncodeWindow(Representation r, const ChannelLayout& layout, const double* angles, int frames,
                  float* features);
// The training target for a clean window whose noisy version was encoded from `noisy_angles`:
// Euler values are shifted by whole turns to lie nearest the encoded noisy values, so the
// target never asks for a 360-degree jump the input does not have (kEuler keeps the raw
// clean values: that is the paper's set-up).
void EncodeTarget(Representation r, const ChannelLayout& layout, const double* clean_angles,
                  const double* noisy_angles, int frames, float* target);
// One frame of features back to an angle vector; Euler angles are chosen nearest `near_angles`
// (e.g. the input frame), so a stream of outputs stays continuous.
void DecodeFrame(Representation r, const ChannelLayout& layout, const float* features,
                 const double* near_angles, double* angles);
// One angle vector as each feature joint's 6D rotation, in double: 6 values per joint
// (6 x num_joints), as kRot6d encodes it; and back, each joint on the Euler branch nearest
// near_angles' (DecodeRot6dJoint), the 6D values orthonormalised first.
void AnglesToRot6d(const ChannelLayout& layout, const double* angles, double* six);
void Rot6dToAngles(const ChannelLayout& layout, const double* six, const double* near_angles,
                   double* angles);
// Joint `joint`'s Euler angles (degrees, into angles[3 joint .. 3 joint + 2]) from its 6D
// rotation (orthonormalised first: the network's output need not be), on the branch nearest
// near_angles' (the whole frame's, as DecodeFrame takes them).
void DecodeRot6dJoint(const ChannelLayout& layout, int joint, const Rot6d& r6,
                      const double* near_angles, double* angles);

}  // namespace mocap
