#include "denoise/channel_layout.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include "ik/input_error.h"

namespace mocap {

ChannelLayout ChannelLayout::FromSkeleton(const Skeleton& skeleton) {
  ChannelLayout layout;
  layout.num_channels = skeleton.num_channels();
  // A placement root: the BVH root when some other joint has its own position channels.
  bool placement_root = false;
  for (int j = 1; j < skeleton.num_joints(); ++j)
    placement_root |= skeleton.channels(j).has_position();

  std::vector<bool> is_angle(skeleton.num_channels(), false);
  std::vector<int> feature_of(skeleton.num_joints(), -1);
  for (int j = 0; j < skeleton.num_joints(); ++j) {
    const JointChannels& ch = skeleton.channels(j);
    if (!ch.has_rotation() || (j == 0 && placement_root)) continue;
    const int f = layout.num_joints();
    feature_of[j] = f;
    layout.joints.push_back(j);
    layout.orders.push_back(ch.rotation_order);
    layout.names.push_back(skeleton.name(j));
    for (int a = 0; a < 3; ++a) {
      layout.angle_channels.push_back(ch.rotation[a]);
      is_angle[ch.rotation[a]] = true;
    }
    int p = skeleton.parent(j);
    while (p >= 0 && feature_of[p] < 0) p = skeleton.parent(p);
    layout.parent.push_back(p >= 0 ? feature_of[p] : -1);
  }
  if (layout.joints.empty())
    throw InputError("skeleton", "no joint with rotation channels to denoise");

  const int n = layout.num_joints();
  layout.subtree_end.assign(n, n);
  for (int f = 0; f < n; ++f) {
    for (int g = f + 1; g < n; ++g) {
      if (!skeleton.IsAncestorOrSelf(layout.joints[f], layout.joints[g])) {
        layout.subtree_end[f] = g;
        break;
      }
    }
  }
  for (int j = 0; j < skeleton.num_joints(); ++j) {
    const std::vector<ChannelType>& types = skeleton.channel_types(j);
    const JointChannels& ch = skeleton.channels(j);
    for (int k = 0; k < ch.count; ++k) {
      const int index = ch.first + k;
      if (is_angle[index]) continue;
      layout.root_channels.push_back(index);
      layout.root_channel_is_angle.push_back(!IsPosition(types[k]));
    }
  }
  return layout;
}

std::string ChannelLayout::Signature() const {
  std::string s;
  for (int f = 0; f < num_joints(); ++f) {
    if (f) s += ',';
    s += names[f] + ':' + EulerOrderName(orders[f]);
  }
  return s;
}

void ChannelLayout::AnglesFromFrame(const double* frame, double* angles) const {
  for (int a = 0; a < num_angles(); ++a) angles[a] = frame[angle_channels[a]];
}

void ChannelLayout::AnglesToFrame(const double* angles, double* frame) const {
  for (int a = 0; a < num_angles(); ++a) frame[angle_channels[a]] = angles[a];
}

std::string RepresentationName(Representation r) {
  switch (r) {
    case Representation::kEuler:
      return "euler";
    case Representation::kEulerUnwrapped:
      return "euler-unwrapped";
    case Representation::kRot6d:
      return "rot6d";
  }
  return "?";
}

std::optional<Representation> ParseRepresentation(std::string_view name) {
  for (Representation r :
       {Representation::kEuler, Representation::kEulerUnwrapped, Representation::kRot6d}) {
    if (RepresentationName(r) == name) return r;
  }
  return std::nullopt;
}

int FeatureWidth(Representation r, int num_joints) {
  return (r == Representation::kRot6d ? 6 : 3) * num_joints;
}

namespace {

Eigen::Vector3d JointAngles(const double* angles, int f) {
  return Eigen::Vector3d(angles[3 * f], angles[3 * f + 1], angles[3 * f + 2]);
}

// Unwraps each angle along the window and shifts it by whole turns so the last frame lies in
// (-180, 180].
void UnwrapWindow(const double* angles, int frames, int num_angles, double* out) {
  for (int i = 0; i < frames * num_angles; ++i) out[i] = angles[i];
  for (int a = 0; a < num_angles; ++a) {
    UnwrapDeg(out + a, frames, num_angles);
    const double last = out[(frames - 1) * num_angles + a];
    const double shift = WrapDeg(last) - last;
    for (int t = 0; t < frames; ++t) out[t * num_angles + a] += shift;
  }
}

}  // namespace

void EncodeWindow(Representation r, const ChannelLayout& layout, const double* angles, int frames,
                  float* features) {
  const int na = layout.num_angles();
  switch (r) {
    case Representation::kEuler:
      for (int i = 0; i < frames * na; ++i) features[i] = static_cast<float>(angles[i]);
      return;
    case Representation::kEulerUnwrapped: {
      thread_local std::vector<double> unwrapped;
      unwrapped.resize(static_cast<size_t>(frames) * na);
      UnwrapWindow(angles, frames, na, unwrapped.data());
      for (int i = 0; i < frames * na; ++i) features[i] = static_cast<float>(unwrapped[i]);
      return;
    }
    case Representation::kRot6d: {
      const int width = 6 * layout.num_joints();
      thread_local std::vector<double> six;
      six.resize(width);
      for (int t = 0; t < frames; ++t) {
        AnglesToRot6d(layout, angles + static_cast<size_t>(t) * na, six.data());
        float* out = features + static_cast<size_t>(t) * width;
        for (int k = 0; k < width; ++k) out[k] = static_cast<float>(six[k]);
      }
      return;
    }
  }
}

void EncodeTarget(Representation r, const ChannelLayout& layout, const double* clean_angles,
                  const double* noisy_angles, int frames, float* target) {
  const int na = layout.num_angles();
  if (r != Representation::kEulerUnwrapped) {
    EncodeWindow(r, layout, clean_angles, frames, target);
    return;
  }
  thread_local std::vector<double> unwrapped;
  unwrapped.resize(static_cast<size_t>(frames) * na);
  UnwrapWindow(noisy_angles, frames, na, unwrapped.data());
  for (int i = 0; i < frames * na; ++i) {
    target[i] = static_cast<float>(unwrapped[i] + WrapDeg(clean_angles[i] - unwrapped[i]));
  }
}

void DecodeFrame(Representation r, const ChannelLayout& layout, const float* features,
                 const double* near_angles, double* angles) {
  const int na = layout.num_angles();
  if (r != Representation::kRot6d) {
    for (int a = 0; a < na; ++a) {
      angles[a] = near_angles[a] + WrapDeg(static_cast<double>(features[a]) - near_angles[a]);
    }
    return;
  }
  for (int f = 0; f < layout.num_joints(); ++f) {
    Rot6d r6;
    for (int k = 0; k < 6; ++k) r6[k] = features[6 * f + k];
    DecodeRot6dJoint(layout, f, r6, near_angles, angles);
  }
}

void AnglesToRot6d(const ChannelLayout& layout, const double* angles, double* six) {
  for (int f = 0; f < layout.num_joints(); ++f) {
    const Rot6d r6 = Rot6dFromMatrix(MatrixFromEuler(JointAngles(angles, f), layout.orders[f]));
    std::copy(r6.data(), r6.data() + 6, six + 6 * f);
  }
}

void Rot6dToAngles(const ChannelLayout& layout, const double* six, const double* near_angles,
                   double* angles) {
  for (int f = 0; f < layout.num_joints(); ++f)
    DecodeRot6dJoint(layout, f, Eigen::Map<const Rot6d>(six + 6 * f), near_angles, angles);
}

void DecodeRot6dJoint(const ChannelLayout& layout, int joint, const Rot6d& r6,
                      const double* near_angles, double* angles) {
  const Eigen::Vector3d e = EulerFromMatrixNear(MatrixFromRot6d(r6), layout.orders[joint],
                                                JointAngles(near_angles, joint));
  for (int k = 0; k < 3; ++k) angles[3 * joint + k] = e[k];
}

}  // namespace mocap
