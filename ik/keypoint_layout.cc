#include "ik/keypoint_layout.h"

#include <cctype>

namespace mocap {
namespace {

// Builds left/right pairs from names "left_*" / "right_*".
KeypointLayout MakeLayout(std::string name, std::vector<std::string> keypoints) {
  KeypointLayout layout{std::move(name), std::move(keypoints), {}};
  for (int i = 0; i < layout.size(); ++i) {
    const std::string& k = layout.keypoints[i];
    if (k.rfind("left_", 0) != 0) continue;
    const int mirror = layout.Find("right_" + k.substr(5));
    if (mirror >= 0) layout.left_right.emplace_back(i, mirror);
  }
  return layout;
}

std::string Normalize(std::string_view name) {
  std::string out;
  for (char c : name) {
    if (c != '_' && c != '-') out += static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  }
  return out;
}

}  // namespace

int KeypointLayout::Find(std::string_view keypoint) const {
  for (int i = 0; i < size(); ++i) {
    if (keypoints[i] == keypoint) return i;
  }
  return -1;
}

int KeypointLayout::Mirror(int index) const {
  for (const auto& [left, right] : left_right) {
    if (left == index) return right;
    if (right == index) return left;
  }
  return index;
}

const KeypointLayout& Coco17() {
  static const KeypointLayout layout = MakeLayout(
      "COCO_17", {"nose", "left_eye", "right_eye", "left_ear", "right_ear", "left_shoulder",
                  "right_shoulder", "left_elbow", "right_elbow", "left_wrist", "right_wrist",
                  "left_hip", "right_hip", "left_knee", "right_knee", "left_ankle", "right_ankle"});
  return layout;
}

const KeypointLayout& Halpe26() {
  static const KeypointLayout layout = [] {
    std::vector<std::string> names = Coco17().keypoints;
    for (const char* extra : {"head", "neck", "mid_hip", "left_big_toe", "right_big_toe",
                              "left_small_toe", "right_small_toe", "left_heel", "right_heel"}) {
      names.push_back(extra);
    }
    return MakeLayout("HALPE_26", std::move(names));
  }();
  return layout;
}

const KeypointLayout& Body25() {
  static const KeypointLayout layout = MakeLayout(
      "BODY_25",
      {"nose", "neck", "right_shoulder", "right_elbow", "right_wrist", "left_shoulder",
       "left_elbow", "left_wrist", "mid_hip", "right_hip", "right_knee", "right_ankle", "left_hip",
       "left_knee", "left_ankle", "right_eye", "left_eye", "right_ear", "left_ear", "left_big_toe",
       "left_small_toe", "left_heel", "right_big_toe", "right_small_toe", "right_heel"});
  return layout;
}

const KeypointLayout* FindKeypointLayout(std::string_view name) {
  const std::string wanted = Normalize(name);
  for (const KeypointLayout* layout : {&Coco17(), &Halpe26(), &Body25()}) {
    if (Normalize(layout->name) == wanted) return layout;
  }
  return nullptr;
}

std::string KnownKeypointLayouts() { return "COCO_17, HALPE_26, BODY_25"; }

}  // namespace mocap
