#include "ik/skeleton.h"

#include <functional>

#include "ik/input_error.h"

namespace mocap {

std::string ChannelName(ChannelType type) {
  static const char* const kNames[] = {"Xposition", "Yposition", "Zposition",
                                       "Xrotation", "Yrotation", "Zrotation"};
  return kNames[static_cast<int>(type)];
}

bool ParseChannelName(std::string_view name, ChannelType* type) {
  for (int n = 0; n < 6; ++n) {
    if (ChannelName(static_cast<ChannelType>(n)) == name) {
      *type = static_cast<ChannelType>(n);
      return true;
    }
  }
  return false;
}

std::string EndSiteName(const std::string& parent_name) { return parent_name + "_End"; }

Skeleton Skeleton::Build(const RawSkeleton& raw) {
  Skeleton s;
  std::function<void(const RawJoint&, int)> add = [&](const RawJoint& joint, int parent) {
    const int index = s.num_joints();
    std::string name = joint.name;
    if (joint.is_end_site) {
      name = EndSiteName(s.names_[parent]);
      for (int k = 2; s.index_.count(name); ++k) name = EndSiteName(s.names_[parent]) + std::to_string(k);
    }
    if (name.empty()) throw InputError("skeleton", "joint " + std::to_string(index) + " has no name");
    if (s.index_.count(name)) throw InputError("skeleton", "joint name '" + name + "' appears twice");

    JointChannels layout;
    layout.first = s.num_channels_;
    layout.count = static_cast<int>(joint.channels.size());
    std::array<int, 3> rotation_axes = {-1, -1, -1};
    int num_rotations = 0, num_positions = 0;
    for (int c = 0; c < layout.count; ++c) {
      const ChannelType type = joint.channels[c];
      const int axis = ChannelAxis(type);
      if (IsPosition(type)) {
        if (layout.position[axis] >= 0)
          throw InputError("skeleton", "joint '" + name + "' lists " + ChannelName(type) + " twice");
        layout.position[axis] = layout.first + c;
        ++num_positions;
      } else {
        for (int r = 0; r < num_rotations; ++r) {
          if (rotation_axes[r] == axis)
            throw InputError("skeleton", "joint '" + name + "' lists " + ChannelName(type) + " twice");
        }
        rotation_axes[num_rotations] = axis;
        layout.rotation[num_rotations] = layout.first + c;
        ++num_rotations;
      }
    }
    if (num_positions != 0 && num_positions != 3)
      throw InputError("skeleton", "joint '" + name + "' has " + std::to_string(num_positions) +
                                       " position channels; 0 or 3 are supported");
    if (num_rotations != 0 && num_rotations != 3)
      throw InputError("skeleton", "joint '" + name + "' has " + std::to_string(num_rotations) +
                                       " rotation channels; 0 or 3 are supported");
    if (num_rotations == 3)
      layout.rotation_order = *EulerOrderFromAxes(rotation_axes[0], rotation_axes[1], rotation_axes[2]);

    s.names_.push_back(name);
    s.parents_.push_back(parent);
    s.offsets_.push_back(joint.offset);
    s.is_end_site_.push_back(joint.is_end_site);
    s.channels_.push_back(layout);
    s.channel_types_.push_back(joint.channels);
    s.index_[name] = index;
    s.num_channels_ += layout.count;
    for (const RawJoint& child : joint.children) add(child, index);
  };
  add(raw.root, -1);
  return s;
}

RawSkeleton Skeleton::ToRaw() const {
  std::vector<RawJoint> joints(num_joints());
  for (int j = 0; j < num_joints(); ++j) {
    joints[j].name = is_end_site_[j] ? std::string() : names_[j];
    joints[j].offset = offsets_[j];
    joints[j].channels = channel_types_[j];
    joints[j].is_end_site = is_end_site_[j];
  }
  // Children come after their parents: attach from the back so every subtree is complete
  // before it is moved into its parent.
  for (int j = num_joints() - 1; j > 0; --j) {
    auto& siblings = joints[parents_[j]].children;
    siblings.insert(siblings.begin(), std::move(joints[j]));
  }
  RawSkeleton raw;
  if (!joints.empty()) raw.root = std::move(joints[0]);
  return raw;
}

int Skeleton::Find(std::string_view name) const {
  auto it = index_.find(std::string(name));
  return it == index_.end() ? -1 : it->second;
}

bool Skeleton::IsAncestorOrSelf(int ancestor, int joint) const {
  for (int j = joint; j >= 0; j = parents_[j]) {
    if (j == ancestor) return true;
  }
  return false;
}

std::vector<int> Skeleton::Joints() const {
  std::vector<int> joints;
  for (int j = 0; j < num_joints(); ++j) {
    if (!is_end_site_[j]) joints.push_back(j);
  }
  return joints;
}

std::vector<int> Skeleton::RotationChannelIndices() const {
  std::vector<int> indices;
  for (const JointChannels& layout : channels_) {
    if (layout.has_rotation()) indices.insert(indices.end(), layout.rotation.begin(), layout.rotation.end());
  }
  return indices;
}

Skeleton Skeleton::WithOffsets(const std::vector<Eigen::Vector3d>& offsets) const {
  if (offsets.size() != offsets_.size()) throw CheckError("WithOffsets: one offset per joint expected");
  Skeleton copy = *this;
  copy.offsets_ = offsets;
  return copy;
}

}  // namespace mocap
