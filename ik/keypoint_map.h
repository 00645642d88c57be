// Keypoint maps: which skeleton joint each detector keypoint sits on, and where.
//
// File format (YAML):
//   layout: HALPE_26            # a layout FindKeypointLayout knows
//   skeleton_units: cm          # m, cm or mm: the skeleton's (and the offsets') unit
//   keypoints:
//     left_shoulder: {joint: UpperArm_L}                 # on the joint centre
//     nose: {joint: Head, offset: [9.5, 3.0, 0.0]}       # offset in the joint's frame
//     left_heel: {joint: Foot_L, offset: [...], weight: 0.5}
// Keypoints not listed are not used by the IK.
#pragma once

#include <Eigen/Core>
#include <string>
#include <vector>

#include "ik/fk.h"
#include "ik/keypoint_layout.h"
#include "ik/skeleton.h"

namespace mocap {

struct KeypointBinding {
  int joint = -1;                                    // -1: keypoint not bound
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();  // in the joint's frame, skeleton units
  double weight = 1.0;                               // relative weight in the IK

  bool bound() const { return joint >= 0; }
};

struct KeypointMap {
  const KeypointLayout* layout = nullptr;
  double skeleton_unit_m = 1.0;            // metres per skeleton unit (0.01 for cm)
  std::vector<KeypointBinding> bindings;   // one per layout keypoint

  int num_bound() const;
};

// Parses a map for `skeleton`. Throws InputError naming the source, line and field: an
// unknown layout, keypoint or joint, an offset that is not three finite numbers, a weight
// that is not positive, an unknown key.
KeypointMap ParseKeypointMap(const std::string& yaml_text, const std::string& source,
                             const Skeleton& skeleton);
KeypointMap LoadKeypointMap(const std::string& path, const Skeleton& skeleton);

// World position of each keypoint in metres (x_in_world = R_joint * offset + p_joint, scaled);
// unbound keypoints get NaN. `keypoints_m` is resized only when needed.
void KeypointsFromPose(const KeypointMap& map, const WorldPose& world,
                       std::vector<Eigen::Vector3d>* keypoints_m);

}  // namespace mocap
