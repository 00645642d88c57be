#include "ik/keypoint_map.h"

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <limits>

#include "ik/bvh.h"
#include "ik/input_error.h"

namespace mocap {
namespace {

[[noreturn]] void Fail(const std::string& source, const YAML::Node& node, const std::string& message) {
  throw InputError(source, node.Mark().line + 1, message);
}

// The text of a scalar node; anything else (a list, a map, nothing) is an error naming `field`.
std::string Scalar(const std::string& source, const YAML::Node& node, const std::string& field) {
  if (!node.IsScalar()) Fail(source, node, field + ": expected a single value");
  return node.Scalar();
}

double ParseUnit(const std::string& source, const YAML::Node& node) {
  const std::string unit = Scalar(source, node, "skeleton_units");
  if (unit == "m") return 1.0;
  if (unit == "cm") return 0.01;
  if (unit == "mm") return 0.001;
  Fail(source, node, "skeleton_units: '" + unit + "' is not one of m, cm, mm");
}

double ParseFinite(const std::string& source, const YAML::Node& node, const std::string& field) {
  const std::string text = Scalar(source, node, field);
  double value;
  try {
    value = node.as<double>();
  } catch (const YAML::Exception&) {
    Fail(source, node, field + ": '" + text + "' is not a number");
  }
  if (!std::isfinite(value)) Fail(source, node, field + " is not finite");
  return value;
}

}  // namespace

int KeypointMap::num_bound() const {
  int n = 0;
  for (const KeypointBinding& b : bindings) n += b.bound();
  return n;
}

namespace {

KeypointMap ParseKeypointMapYaml(const std::string& yaml_text, const std::string& source,
                                 const Skeleton& skeleton) {
  YAML::Node root;
  try {
    root = YAML::Load(yaml_text);
  } catch (const YAML::Exception& e) {
    throw InputError(source, e.mark.line + 1, "not valid YAML: " + e.msg);
  }
  if (!root.IsMap()) throw InputError(source, "expected a mapping with layout, skeleton_units, keypoints");

  KeypointMap map;
  for (const auto& entry : root) {
    const std::string key = Scalar(source, entry.first, "key");
    if (key != "layout" && key != "skeleton_units" && key != "keypoints")
      Fail(source, entry.first, "unknown key '" + key + "' (expected layout, skeleton_units, keypoints)");
  }
  if (!root["layout"]) throw InputError(source, "missing 'layout'");
  const std::string layout = Scalar(source, root["layout"], "layout");
  map.layout = FindKeypointLayout(layout);
  if (!map.layout)
    Fail(source, root["layout"], "layout: unknown '" + layout + "' (known: " + KnownKeypointLayouts() + ")");
  if (!root["skeleton_units"]) throw InputError(source, "missing 'skeleton_units' (m, cm or mm)");
  map.skeleton_unit_m = ParseUnit(source, root["skeleton_units"]);
  map.bindings.assign(map.layout->size(), KeypointBinding{});

  const YAML::Node keypoints = root["keypoints"];
  if (!keypoints || !keypoints.IsMap()) throw InputError(source, "missing 'keypoints' mapping");
  for (const auto& entry : keypoints) {
    const std::string name = Scalar(source, entry.first, "keypoints");
    const int index = map.layout->Find(name);
    if (index < 0) Fail(source, entry.first, "keypoints: '" + name + "' is not a " + map.layout->name + " keypoint");
    const YAML::Node& spec = entry.second;
    if (!spec.IsMap()) Fail(source, spec, "keypoints." + name + ": expected {joint: NAME, offset: [x, y, z]}");
    KeypointBinding binding;
    for (const auto& field : spec) {
      const std::string key = Scalar(source, field.first, "keypoints." + name);
      const std::string where = "keypoints." + name + "." + key;
      if (key == "joint") {
        const std::string joint = Scalar(source, field.second, where);
        binding.joint = skeleton.Find(joint);
        if (binding.joint < 0) Fail(source, field.second, where + ": the skeleton has no joint '" + joint + "'");
      } else if (key == "offset") {
        if (!field.second.IsSequence() || field.second.size() != 3)
          Fail(source, field.second, where + ": expected three numbers [x, y, z]");
        for (int a = 0; a < 3; ++a) binding.offset[a] = ParseFinite(source, field.second[a], where);
      } else if (key == "weight") {
        binding.weight = ParseFinite(source, field.second, where);
        if (binding.weight <= 0) Fail(source, field.second, where + " must be positive");
      } else {
        Fail(source, field.first, "keypoints." + name + ": unknown key '" + key + "' (expected joint, offset, weight)");
      }
    }
    if (binding.joint < 0) Fail(source, spec, "keypoints." + name + ": missing 'joint'");
    map.bindings[index] = binding;
  }
  if (map.num_bound() == 0) throw InputError(source, "no keypoint is bound to a joint");
  return map;
}

}  // namespace

KeypointMap ParseKeypointMap(const std::string& yaml_text, const std::string& source,
                             const Skeleton& skeleton) {
  try {
    return ParseKeypointMapYaml(yaml_text, source, skeleton);
  } catch (const YAML::Exception& e) {  // anything the checks above did not foresee
    throw InputError(source, e.mark.line + 1, e.msg);
  }
}

KeypointMap LoadKeypointMap(const std::string& path, const Skeleton& skeleton) {
  return ParseKeypointMap(ReadFileText(path), path, skeleton);
}

void KeypointsFromPose(const KeypointMap& map, const WorldPose& world,
                       std::vector<Eigen::Vector3d>* keypoints_m) {
  if (keypoints_m->size() != map.bindings.size()) keypoints_m->resize(map.bindings.size());
  for (size_t k = 0; k < map.bindings.size(); ++k) {
    const KeypointBinding& b = map.bindings[k];
    if (!b.bound()) {
      (*keypoints_m)[k].setConstant(std::numeric_limits<double>::quiet_NaN());
      continue;
    }
    (*keypoints_m)[k] =
        (world.position[b.joint] + world.orientation[b.joint] * b.offset) * map.skeleton_unit_m;
  }
}

}  // namespace mocap
