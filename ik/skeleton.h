// Skeletons: the editable tree parsed from a file (RawSkeleton) and the immutable flat
// runtime form (Skeleton) that every per-frame stage works on.
#pragma once

#include <Eigen/Core>
#include <array>
#include <string>
#include <string_view>
#include <unordered_map>
#include <vector>

#include "ik/rotation.h"

namespace mocap {

enum class ChannelType { kXposition, kYposition, kZposition, kXrotation, kYrotation, kZrotation };

// "Xposition", "Zrotation", ...
std::string ChannelName(ChannelType type);
bool ParseChannelName(std::string_view name, ChannelType* type);
inline bool IsPosition(ChannelType t) { return t <= ChannelType::kZposition; }
inline int ChannelAxis(ChannelType t) { return static_cast<int>(t) % 3; }

// One joint of the editable tree. An End Site has no channels and no children.
struct RawJoint {
  std::string name;
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();  // joint origin in the parent's frame
  std::vector<ChannelType> channels;
  std::vector<RawJoint> children;
  bool is_end_site = false;
};

struct RawSkeleton {
  RawJoint root;
};

// Where one joint's channels sit in a frame's channel vector.
struct JointChannels {
  int first = 0;  // index of the joint's first channel
  int count = 0;
  // Frame index of the X, Y, Z position channels (-1 when the joint has none: its
  // translation is then its offset).
  std::array<int, 3> position = {-1, -1, -1};
  // Frame indices of the three rotation channels in listed order, or all -1.
  std::array<int, 3> rotation = {-1, -1, -1};
  EulerOrder rotation_order = EulerOrder::kZXY;

  bool has_position() const { return position[0] >= 0; }
  bool has_rotation() const { return rotation[0] >= 0; }
};

// Flat skeleton: joints (End Sites included) in depth-first order, every parent before its
// children, joint 0 the root. Build() checks the channel layout: a joint has either no
// position channels or all three, and either no rotation channels or one per axis.
class Skeleton {
 public:
  Skeleton() = default;

  // Throws InputError (source "skeleton") naming the joint when the layout is unsupported.
  static Skeleton Build(const RawSkeleton& raw);
  RawSkeleton ToRaw() const;

  int num_joints() const { return static_cast<int>(names_.size()); }
  int num_channels() const { return num_channels_; }

  const std::string& name(int joint) const { return names_[joint]; }
  int parent(int joint) const { return parents_[joint]; }
  const std::vector<int>& parents() const { return parents_; }
  const Eigen::Vector3d& offset(int joint) const { return offsets_[joint]; }
  bool is_end_site(int joint) const { return is_end_site_[joint]; }
  const JointChannels& channels(int joint) const { return channels_[joint]; }
  const std::vector<ChannelType>& channel_types(int joint) const { return channel_types_[joint]; }

  // Index of the joint named `name`, or -1.
  int Find(std::string_view name) const;
  // True when `ancestor` is `joint` or lies on the path from the root to it.
  bool IsAncestorOrSelf(int ancestor, int joint) const;
  // Joints that are not End Sites.
  std::vector<int> Joints() const;
  // Frame indices of every rotation channel, joint by joint in listed order.
  std::vector<int> RotationChannelIndices() const;

  // A copy with each joint's offset replaced (e.g. bone lengths scaled to a subject).
  Skeleton WithOffsets(const std::vector<Eigen::Vector3d>& offsets) const;

 private:
  std::vector<std::string> names_;
  std::vector<int> parents_;
  std::vector<Eigen::Vector3d> offsets_;
  std::vector<bool> is_end_site_;
  std::vector<JointChannels> channels_;
  std::vector<std::vector<ChannelType>> channel_types_;
  std::unordered_map<std::string, int> index_;
  int num_channels_ = 0;
};

// Name given to the End Site below `parent_name` in the flat skeleton.
std::string EndSiteName(const std::string& parent_name);

}  // namespace mocap
