#include "capture/openpose_json.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <set>

#include "ik/bvh.h"
#include "ik/input_error.h"

namespace mocap {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

std::string NormalizeName(std::string_view name) {
  std::string out;
  for (char c : name) {
    if (c != '_' && c != '-' && c != ' ')
      out += static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  }
  return out;
}

}  // namespace

void ParseOpenPoseJson(std::string_view text, const std::string& source,
                       const KeypointLayout& layout, CameraFrame2D* frame) {
  json doc;
  try {
    doc = json::parse(text.begin(), text.end());
  } catch (const json::parse_error& e) {
    throw InputError(source, "not valid JSON (byte " + std::to_string(e.byte) + ")");
  } catch (const json::exception& e) {  // e.g. a number too large for a double
    throw InputError(source, std::string("not valid JSON: ") + e.what());
  }
  if (!doc.is_object() || !doc.contains("people") || !doc["people"].is_array()) {
    throw InputError(source, "people: missing (expected an OpenPose keypoint file)");
  }
  const json& people = doc["people"];
  const int n = static_cast<int>(people.size());
  const size_t expected = 3 * static_cast<size_t>(layout.size());
  frame->Resize(&layout, n);
  for (int p = 0; p < n; ++p) {
    const std::string field = "people[" + std::to_string(p) + "].pose_keypoints_2d";
    const json& person = people[p];
    if (!person.is_object() || !person.contains("pose_keypoints_2d"))
      throw InputError(source, field + ": missing");
    const json& values = person["pose_keypoints_2d"];
    if (!values.is_array() || values.size() != expected) {
      throw InputError(source, field + ": expected " + std::to_string(expected) + " numbers (" +
                                   layout.name + "), got " +
                                   (values.is_array() ? std::to_string(values.size()) : "no list"));
    }
    Span<Keypoint2D> out = frame->person(p);
    for (int k = 0; k < layout.size(); ++k) {
      float v[3];
      for (int i = 0; i < 3; ++i) {
        const json& x = values[3 * k + i];
        const double d = x.is_number() ? x.get<double>() : NAN;
        if (!std::isfinite(d) || std::abs(d) > std::numeric_limits<float>::max()) {
          throw InputError(source, field + ": value " + std::to_string(3 * k + i) +
                                       " is not a finite number of float range");
        }
        v[i] = static_cast<float>(d);
      }
      out[k] = v[2] > 0.0f ? Keypoint2D{v[0], v[1], v[2]} : Keypoint2D{};
    }
    int track = 0;
    if (person.contains("person_id")) {
      const json& id = person["person_id"];
      const json* first = id.is_array() && !id.empty() ? &id[0] : &id;
      if (first->is_number_integer()) {
        const int64_t value = first->get<int64_t>();
        if (value >= 0 && value <= INT32_MAX) track = static_cast<int>(value);
      }
    }
    frame->track_ids[p] = track;
  }
}

void ReadOpenPoseJson(const std::string& path, const KeypointLayout& layout, CameraFrame2D* frame) {
  ParseOpenPoseJson(ReadFileText(path), path, layout, frame);
}

std::string FormatOpenPoseJson(const CameraFrame2D& frame) {
  std::string out = "{\"version\":1.3,\"people\":[";
  char buffer[64];
  for (int p = 0; p < frame.num_people; ++p) {
    if (p) out += ",";
    const int id = frame.track_ids[p] > 0 ? frame.track_ids[p] : -1;
    out += "{\"person_id\":[" + std::to_string(id) + "],\"pose_keypoints_2d\":[";
    const Span<const Keypoint2D> kp = frame.person(p);
    for (int k = 0; k < frame.num_keypoints(); ++k) {
      if (k) out += ",";
      if (kp[k].detected()) {
        std::snprintf(buffer, sizeof(buffer), "%.3f,%.3f,%.5f", kp[k].x, kp[k].y, kp[k].confidence);
        out += buffer;
      } else {
        out += "0,0,0";
      }
    }
    out +=
        "],\"face_keypoints_2d\":[],\"hand_left_keypoints_2d\":[],\"hand_right_keypoints_2d\":[],"
        "\"pose_keypoints_3d\":[],\"face_keypoints_3d\":[],\"hand_left_keypoints_3d\":[],"
        "\"hand_right_keypoints_3d\":[]}";
  }
  out += "]}\n";
  return out;
}

void WriteOpenPoseJson(const std::string& path, const CameraFrame2D& frame) {
  std::ofstream out(path, std::ios::binary);
  out << FormatOpenPoseJson(frame);
  if (!out.flush()) throw InputError(path, "cannot write");
}

int64_t FrameNumberFromFileName(std::string_view file_name) {
  std::string_view stem = file_name;
  const size_t dot = stem.rfind('.');
  if (dot != std::string_view::npos) stem = stem.substr(0, dot);
  size_t end = stem.size();
  while (end > 0 && !std::isdigit(static_cast<unsigned char>(stem[end - 1]))) --end;
  if (end == 0) return -1;
  size_t begin = end;
  while (begin > 0 && std::isdigit(static_cast<unsigned char>(stem[begin - 1]))) --begin;
  if (end - begin > 18) return -1;
  int64_t value = 0;
  for (size_t i = begin; i < end; ++i) value = value * 10 + (stem[i] - '0');
  return value;
}

std::string OpenPoseFileName(const std::string& camera, int64_t frame_number) {
  char digits[32];
  std::snprintf(digits, sizeof(digits), "%012lld", static_cast<long long>(frame_number));
  return camera + "_" + digits + "_keypoints.json";
}

OpenPoseFolders::OpenPoseFolders(const std::string& root, const Rig& rig,
                                 const KeypointLayout& layout)
    : layout_(layout) {
  std::error_code ec;
  if (!fs::is_directory(root, ec)) throw InputError(root, "not a folder");
  std::vector<std::string> found;  // folder names ending in _json
  fs::directory_iterator entries(root, ec);
  if (ec) throw InputError(root, "cannot read the folder: " + ec.message());
  for (const fs::directory_entry& e : entries) {
    const std::string name = e.path().filename().string();
    if (e.is_directory(ec) && name.size() > 5 && name.compare(name.size() - 5, 5, "_json") == 0)
      found.push_back(name);
  }
  std::sort(found.begin(), found.end());
  if (found.empty()) throw InputError(root, "no <camera>_json folders");

  folders_.assign(rig.size(), "");
  for (int c = 0; c < rig.size(); ++c) {
    for (const std::string& f : found) {
      if (NormalizeName(f.substr(0, f.size() - 5)) == NormalizeName(rig.cameras[c].name))
        folders_[c] = f;
    }
    if (folders_[c].empty()) matched_by_name_ = false;
  }
  if (!matched_by_name_) {
    if (static_cast<int>(found.size()) != rig.size()) {
      std::string names;
      for (const std::string& f : found) names += (names.empty() ? "" : ", ") + f;
      throw InputError(root, std::to_string(found.size()) + " _json folders (" + names + ") for " +
                                 std::to_string(rig.size()) +
                                 " cameras, and their names do not match the calibration's");
    }
    folders_ = found;
  }

  files_.resize(rig.size());
  std::set<int64_t> all;
  for (int c = 0; c < rig.size(); ++c) {
    const fs::path dir = fs::path(root) / folders_[c];
    folders_[c] = dir.string();
    fs::directory_iterator files(dir, ec);
    if (ec) throw InputError(dir.string(), "cannot read the folder: " + ec.message());
    for (const fs::directory_entry& e : files) {
      if (!e.is_regular_file(ec) || e.path().extension() != ".json") continue;
      const int64_t frame = FrameNumberFromFileName(e.path().filename().string());
      if (frame < 0) continue;
      auto [it, inserted] = files_[c].emplace(frame, e.path().string());
      if (!inserted) {
        throw InputError(dir.string(), "frame " + std::to_string(frame) +
                                           " twice: " + fs::path(it->second).filename().string() +
                                           " and " + e.path().filename().string());
      }
      all.insert(frame);
    }
  }
  frame_numbers_.assign(all.begin(), all.end());
}

bool OpenPoseFolders::Has(int camera, int64_t frame_number) const {
  return files_[camera].count(frame_number) > 0;
}

bool OpenPoseFolders::Read(int camera, int64_t frame_number, CameraFrame2D* frame) const {
  const auto it = files_[camera].find(frame_number);
  if (it == files_[camera].end()) return false;
  ReadOpenPoseJson(it->second, layout_, frame);
  frame->camera = camera;
  frame->frame_number = frame_number;
  return true;
}

}  // namespace mocap
