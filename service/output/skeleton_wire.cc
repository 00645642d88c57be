#include "service/output/skeleton_wire.h"

#include <algorithm>
#include <cctype>
#include <functional>
#include <map>
#include <set>

#include "ik/input_error.h"
#include "ik/rotation.h"

namespace mocap {
namespace {

std::string Lower(std::string_view s) {
  std::string out;
  for (char c : s) out.push_back(static_cast<char>(std::tolower(static_cast<unsigned char>(c))));
  return out;
}

bool IsSeparator(char c) { return c == '_' || c == '.' || c == '-' || c == ' '; }

// Base names (side stripped, lowercase, letters and digits only) -> bone without side.
const std::map<std::string, std::string>& BaseNames() {
  static const std::map<std::string, std::string> names = {
      {"hips", "Hips"},         {"pelvis", "Hips"},       {"spine", "Spine"},
      {"spine1", "Spine"},      {"abdomen", "Spine"},     {"chest", "Chest"},
      {"spine2", "Chest"},      {"thorax", "Chest"},      {"upperchest", "UpperChest"},
      {"spine3", "UpperChest"}, {"neck", "Neck"},         {"head", "Head"},
      {"jaw", "Jaw"},           {"shoulder", "Shoulder"}, {"clavicle", "Shoulder"},
      {"collar", "Shoulder"},   {"upperarm", "UpperArm"}, {"arm", "UpperArm"},
      {"lowerarm", "LowerArm"}, {"forearm", "LowerArm"},  {"hand", "Hand"},
      {"wrist", "Hand"},        {"upperleg", "UpperLeg"}, {"upleg", "UpperLeg"},
      {"thigh", "UpperLeg"},    {"lowerleg", "LowerLeg"}, {"leg", "LowerLeg"},
      {"shin", "LowerLeg"},     {"calf", "LowerLeg"},     {"foot", "Foot"},
      {"ankle", "Foot"},        {"toes", "Toes"},         {"toe", "Toes"},
      {"toebase", "Toes"},      {"eye", "Eye"},
  };
  return names;
}

const std::set<std::string>& SidedBones() {
  static const std::set<std::string> sided = {
      "Shoulder", "UpperArm", "LowerArm", "Hand", "UpperLeg", "LowerLeg", "Foot", "Toes", "Eye"};
  return sided;
}

const std::set<std::string>& AllBones() {
  static const std::set<std::string> all = [] {
    std::set<std::string> s = {"Hips", "Spine", "Chest", "UpperChest", "Neck", "Head", "Jaw"};
    for (const std::string& b : SidedBones()) {
      s.insert("Left" + b);
      s.insert("Right" + b);
    }
    return s;
  }();
  return all;
}

}  // namespace

std::string HumanoidBoneName(std::string_view joint_name) {
  std::string s(joint_name);
  if (const size_t colon = s.rfind(':'); colon != std::string::npos) s = s.substr(colon + 1);
  s = Lower(s);
  std::string side;
  auto strip = [&](std::string_view token, const char* which, bool prefix, bool need_separator) {
    if (!side.empty() || s.size() <= token.size()) return;
    if (prefix && s.compare(0, token.size(), token) == 0 &&
        (!need_separator || IsSeparator(s[token.size()]))) {
      side = which;
      s = s.substr(token.size());
    } else if (!prefix && s.compare(s.size() - token.size(), token.size(), token) == 0 &&
               (!need_separator || IsSeparator(s[s.size() - token.size() - 1]))) {
      side = which;
      s = s.substr(0, s.size() - token.size());
    }
  };
  strip("left", "Left", true, false);
  strip("right", "Right", true, false);
  strip("left", "Left", false, false);
  strip("right", "Right", false, false);
  strip("l", "Left", true, true);
  strip("r", "Right", true, true);
  strip("l", "Left", false, true);
  strip("r", "Right", false, true);
  std::string base;
  for (char c : s)
    if (std::isalnum(static_cast<unsigned char>(c))) base.push_back(c);
  // "hip" alone is the pelvis, "hip" with a side the thigh.
  if (base == "hip") return side.empty() ? "Hips" : side + "UpperLeg";
  auto it = BaseNames().find(base);
  if (it == BaseNames().end()) return "";
  const bool sided = SidedBones().count(it->second) > 0;
  if (sided != !side.empty()) return "";
  return side + it->second;
}

std::vector<std::string> HumanoidBones(
    const Skeleton& skeleton, const std::vector<std::pair<std::string, std::string>>& overrides) {
  std::vector<std::string> bones(skeleton.num_joints());
  std::vector<bool> fixed(skeleton.num_joints(), false);
  std::set<std::string> taken;
  for (const auto& [joint, bone] : overrides) {
    const int j = skeleton.Find(joint);
    if (j < 0) throw InputError("skeleton.humanoid_bones", "unknown joint '" + joint + "'");
    if (!bone.empty() && !AllBones().count(bone))
      throw InputError("skeleton.humanoid_bones", "'" + bone + "' (for joint " + joint +
                                                      ") is not a Unity HumanBodyBones name");
    bones[j] = bone;
    fixed[j] = true;
    if (!bone.empty()) taken.insert(bone);
  }
  for (int j = 0; j < skeleton.num_joints(); ++j) {
    if (fixed[j] || skeleton.is_end_site(j)) continue;
    std::string bone = HumanoidBoneName(skeleton.name(j));
    if (bone.empty() || taken.count(bone)) continue;
    taken.insert(bone);
    bones[j] = bone;
  }
  return bones;
}

std::vector<int> TranslatingJoints(const Skeleton& skeleton) {
  std::vector<int> out;
  for (int j = 0; j < skeleton.num_joints(); ++j)
    if (j == 0 || skeleton.channels(j).has_position()) out.push_back(j);
  return out;
}

pb::SkeletonDef SkeletonDefFromSkeleton(const Skeleton& skeleton, const std::string& subject,
                                        double unit_m,
                                        const std::vector<std::string>& humanoid_bones) {
  MOCAP_CHECK(static_cast<int>(humanoid_bones.size()) == skeleton.num_joints());
  pb::SkeletonDef def;
  def.set_subject(subject);
  def.set_revision(1);
  for (int j = 0; j < skeleton.num_joints(); ++j) {
    def.add_joint_names(skeleton.name(j));
    def.add_parents(skeleton.parent(j));
    pb::Vec3* offset = def.add_rest_offsets_m();
    offset->set_x(skeleton.offset(j).x() * unit_m);
    offset->set_y(skeleton.offset(j).y() * unit_m);
    offset->set_z(skeleton.offset(j).z() * unit_m);
    const JointChannels& ch = skeleton.channels(j);
    def.add_channel_orders(ch.has_rotation() ? EulerOrderName(ch.rotation_order) : "");
    def.add_humanoid_bones(humanoid_bones[j]);
    def.add_end_sites(skeleton.is_end_site(j));
  }
  for (int j : TranslatingJoints(skeleton)) def.add_translating_joints(j);
  return def;
}

Skeleton SkeletonFromDef(const pb::SkeletonDef& def, double scale) {
  const int n = def.joint_names_size();
  auto fail = [&](const std::string& message) {
    throw InputError("skeleton", "definition of '" + def.subject() + "': " + message);
  };
  if (n == 0) fail("no joints");
  if (def.parents_size() != n || def.rest_offsets_m_size() != n || def.channel_orders_size() != n)
    fail("joint_names, parents, rest_offsets_m and channel_orders differ in length");
  if (def.parents(0) != -1) fail("joint 0 must be the root (parent -1)");
  std::set<int> translating(def.translating_joints().begin(), def.translating_joints().end());
  std::vector<std::vector<int>> children(n);
  for (int j = 1; j < n; ++j) {
    const int parent = def.parents(j);
    if (parent < 0 || parent >= j) fail("parents must come before their children");
    children[parent].push_back(j);
  }
  // Depth-first order with parents before children means joint j's subtree is built from
  // indices above j only, so the recursion terminates.
  std::function<RawJoint(int)> build = [&](int j) {
    RawJoint joint;
    joint.name = def.joint_names(j);
    const pb::Vec3& o = def.rest_offsets_m(j);
    joint.offset = Eigen::Vector3d(o.x(), o.y(), o.z()) * scale;
    joint.is_end_site =
        def.end_sites_size() == n ? def.end_sites(j) : def.channel_orders(j).empty();
    if (joint.is_end_site) {
      if (!children[j].empty()) fail("End Site " + joint.name + " has children");
      return joint;
    }
    if (j == 0 || translating.count(j))
      joint.channels = {ChannelType::kXposition, ChannelType::kYposition, ChannelType::kZposition};
    const auto order = EulerOrderFromName(def.channel_orders(j));
    if (!order)
      fail("joint " + joint.name + ": unknown channel order '" + def.channel_orders(j) + "'");
    for (int axis : EulerAxes(*order))
      joint.channels.push_back(
          static_cast<ChannelType>(static_cast<int>(ChannelType::kXrotation) + axis));
    for (int c : children[j]) joint.children.push_back(build(c));
    return joint;
  };
  RawSkeleton raw;
  raw.root = build(0);
  Skeleton skeleton = Skeleton::Build(raw);
  for (int j = 0; j < n; ++j)
    if (skeleton.name(j) != def.joint_names(j)) fail("joints are not in depth-first order");
  return skeleton;
}

Eigen::Quaterniond WireFromWorld(const std::string& world_up) {
  if (world_up == "z")
    return Eigen::Quaterniond(Eigen::AngleAxisd(-M_PI / 2, Eigen::Vector3d::UnitX()));
  return Eigen::Quaterniond::Identity();
}

PoseEncoder::PoseEncoder(const Skeleton& skeleton, double unit_m,
                         const Eigen::Quaterniond& wire_from_world)
    : skeleton_(&skeleton),
      unit_m_(unit_m),
      wire_from_world_(wire_from_world),
      translating_(TranslatingJoints(skeleton)) {
  local_.Resize(skeleton.num_joints());
  previous_.resize(skeleton.num_joints(), Eigen::Quaterniond::Identity());
}

void PoseEncoder::Encode(const double* channels, pb::SubjectPose* pose) {
  LocalPoseFromChannels(*skeleton_, channels, &local_);
  // The root's frame changes with the world: x_in_wire = W * x_in_world.
  local_.rotation[0] = wire_from_world_ * local_.rotation[0];
  local_.translation[0] = wire_from_world_ * local_.translation[0];
  const int n = skeleton_->num_joints();
  auto* rotations = pose->mutable_local_rotations();
  while (rotations->size() < n) rotations->Add();
  while (rotations->size() > n) rotations->RemoveLast();
  for (int j = 0; j < n; ++j) {
    Eigen::Quaterniond q = local_.rotation[j].normalized();
    if (have_previous_)
      q = NearestSign(q, previous_[j]);
    else if (q.w() < 0)
      q.coeffs() = -q.coeffs();
    previous_[j] = q;
    pb::Quat* out = rotations->Mutable(j);
    out->set_x(q.x());
    out->set_y(q.y());
    out->set_z(q.z());
    out->set_w(q.w());
  }
  have_previous_ = true;
  auto* translations = pose->mutable_local_translations_m();
  const int t = static_cast<int>(translating_.size());
  while (translations->size() < t) translations->Add();
  while (translations->size() > t) translations->RemoveLast();
  for (int i = 0; i < t; ++i) {
    const Eigen::Vector3d p = local_.translation[translating_[i]] * unit_m_;
    pb::Vec3* out = translations->Mutable(i);
    out->set_x(p.x());
    out->set_y(p.y());
    out->set_z(p.z());
  }
  *pose->mutable_root_translation_m() = translations->Get(0);
}

bool LocalPoseFromWire(const Skeleton& skeleton, const pb::SkeletonDef& def,
                       const pb::SubjectPose& pose, double scale, LocalPose* local) {
  const int n = skeleton.num_joints();
  if (pose.local_rotations_size() != n || def.joint_names_size() != n ||
      pose.local_translations_m_size() != def.translating_joints_size())
    return false;
  local->Resize(n);
  for (int j = 0; j < n; ++j) {
    const pb::Quat& q = pose.local_rotations(j);
    local->rotation[j] = Eigen::Quaterniond(q.w(), q.x(), q.y(), q.z()).normalized();
    local->translation[j] = skeleton.offset(j);
  }
  for (int i = 0; i < def.translating_joints_size(); ++i) {
    const int j = def.translating_joints(i);
    if (j < 0 || j >= n) return false;
    const pb::Vec3& t = pose.local_translations_m(i);
    local->translation[j] = Eigen::Vector3d(t.x(), t.y(), t.z()) * scale;
  }
  return true;
}

const char* TrackingStateName(pb::TrackingState state) {
  switch (state) {
    case pb::TRACKING_OK:
      return "ok";
    case pb::TRACKING_DEGRADED:
      return "degraded";
    case pb::TRACKING_LOST:
      return "lost";
    case pb::TRACKING_INITIALIZING:
      return "initializing";
    default:
      return "unknown";
  }
}

}  // namespace mocap
