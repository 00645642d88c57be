// Skeletons and poses on the wire: Skeleton <-> pb::SkeletonDef, channel values ->
// pb::SubjectPose (quaternions with continuous sign, metres, the wire's Y-up world) and back.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "ik/fk.h"
#include "ik/skeleton.h"
#include "mocap.pb.h"

namespace mocap {

// Unity HumanBodyBones name for a joint name ("UpperArm_L" -> "LeftUpperArm",
// "mixamorig:LeftUpLeg" -> "LeftUpperLeg", "pelvis" -> "Hips"), "" when none fits.
std::string HumanoidBoneName(std::string_view joint_name);

// Per joint of `skeleton`: its humanoid bone, each bone given to at most one joint (the first in
// depth-first order), End Sites none. `overrides` (joint -> bone) win; "" un-maps a joint.
// Throws InputError (source "skeleton.humanoid_bones") for an unknown joint in `overrides`.
std::vector<std::string> HumanoidBones(
    const Skeleton& skeleton, const std::vector<std::pair<std::string, std::string>>& overrides);

// The definition published for `skeleton`; lengths scaled by unit_m (metres per skeleton unit).
pb::SkeletonDef SkeletonDefFromSkeleton(const Skeleton& skeleton, const std::string& subject,
                                        double unit_m,
                                        const std::vector<std::string>& humanoid_bones);

// A Skeleton for a received definition, lengths in metres * `scale` (100: centimetres). Root and
// translating joints get position channels, every other non-End-Site joint its rotation channels.
// Throws InputError (source "skeleton") when the definition is inconsistent.
Skeleton SkeletonFromDef(const pb::SkeletonDef& def, double scale = 1.0);

// The world-frame change applied on output: identity for a Y-up world; for a Z-up calibration
// world the rotation taking +Z to +Y (x' = x, y' = z, z' = -y).
Eigen::Quaterniond WireFromWorld(const std::string& world_up);

// Turns channel values into SubjectPose messages for one subject, keeping quaternion signs
// continuous from frame to frame. Buffers are reused: no allocation per frame once warm.
class PoseEncoder {
 public:
  PoseEncoder(const Skeleton& skeleton, double unit_m,
              const Eigen::Quaterniond& wire_from_world = Eigen::Quaterniond::Identity());

  // Fills rotations, translations and root translation of *pose (other fields untouched).
  void Encode(const double* channels, pb::SubjectPose* pose);
  // Forget the previous frame (sign continuity starts over).
  void Reset() { have_previous_ = false; }

 private:
  const Skeleton* skeleton_;
  double unit_m_;
  Eigen::Quaterniond wire_from_world_;
  std::vector<int> translating_;
  LocalPose local_;
  QuatVector previous_;
  bool have_previous_ = false;
};

// Joints whose translation is animated: the root and every joint with position channels.
std::vector<int> TranslatingJoints(const Skeleton& skeleton);

// The local pose of a received SubjectPose on the skeleton built by SkeletonFromDef(def, scale):
// rotations as sent, translations of translating joints from the pose (scaled), others the
// skeleton's offsets. False when the pose does not fit the definition (joint counts differ).
bool LocalPoseFromWire(const Skeleton& skeleton, const pb::SkeletonDef& def,
                       const pb::SubjectPose& pose, double scale, LocalPose* local);

// The tracking state as a word ("ok", "degraded", "lost", "initializing"; "unknown" otherwise),
// as `mocap echo` prints it and the viewer's messages carry it.
const char* TrackingStateName(pb::TrackingState state);

}  // namespace mocap
