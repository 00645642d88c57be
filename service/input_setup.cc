#include "service/input_setup.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <utility>

#include "capture/session.h"
#include "ik/bvh.h"
#include "ik/input_error.h"
#include "service/clock.h"
#include "service/config_reader.h"
#include "service/sources/openpose_source.h"
#include "service/sources/replay_source.h"
#include "service/sources/synthetic_source.h"
#include "service/sources/zmq_source.h"
#include "session.pb.h"

namespace mocap {
namespace {

// The skeleton file's hierarchy, its 'Frame Time' line and its first frame (the rest pose the
// IK starts from), text exactly as written: the session header keeps it, so a replay builds
// the very same skeleton and rest pose. Text without them comes back as it is (for ParseBvh to
// name what is missing).
std::string HierarchyAndFirstFrame(const std::string& text) {
  const size_t motion = text.find("\nMOTION");
  if (motion == std::string::npos) return text;
  const size_t frame_time = text.find("Frame Time", motion);
  if (frame_time == std::string::npos) return text;
  const size_t frame_time_end = text.find('\n', frame_time);
  std::string first;
  size_t line = frame_time_end;
  while (line != std::string::npos && line + 1 < text.size()) {
    const size_t end = text.find('\n', line + 1);
    first = text.substr(line + 1, end == std::string::npos ? std::string::npos : end - line - 1);
    if (first.find_first_not_of(" \t\r") != std::string::npos) break;
    first.clear();
    line = end;
  }
  return text.substr(0, motion + 1) + "MOTION\nFrames: " + (first.empty() ? "0" : "1") + "\n" +
         text.substr(frame_time, frame_time_end == std::string::npos ? std::string::npos
                                                                      : frame_time_end - frame_time) +
         "\n" + (first.empty() ? "" : first + "\n");
}

double UnitMetres(const std::string& units, double otherwise) {
  if (units == "m") return 1.0;
  if (units == "cm") return 0.01;
  if (units == "mm") return 0.001;
  return otherwise;
}

// The camera sources (synthetic, zmq, openpose, replay): skeleton and rest pose, keypoint map,
// rig, then the source.
void BuildCameraInput(Config* config, InputSetup* out) {
  Config& c = *config;
  const InputConfig& in = c.input;
  const std::string* map_path = &c.skeleton.keypoint_map;
  std::string skeleton_bvh_text;
  if (in.source == SourceKind::kReplay) {
    // Rotated parts go in the order they were written, whatever order the shell listed them in.
    std::vector<std::pair<int64_t, std::string>> parts;
    for (const std::string& file : c.input.replay.files)
      parts.emplace_back(
          WithField("input.replay.files",
                    [&] { return SessionReader(file).header().creation_time_unix_ns; }),
          file);
    std::stable_sort(parts.begin(), parts.end(),
                     [](const auto& a, const auto& b) { return a.first < b.first; });
    for (size_t i = 0; i < parts.size(); ++i) c.input.replay.files[i] = parts[i].second;
    // The session says what the recording daemon ran: rig, layout, skeleton, keypoint map and
    // its processing settings.
    const SessionSetup session =
        WithField("input.replay.files", [&] { return ReadSessionSetup(in.replay.files[0]); });
    if (!session.config_yaml.empty())
      ApplyProcessingConfig(session.config_yaml, in.replay.files[0] + " (config record)", &c);
    out->rig = session.header.rig;
    c.input.layout = session.header.keypoint_layout;
    skeleton_bvh_text = session.header.skeleton_bvh;
    out->keypoint_map_yaml = session.header.keypoint_map_yaml;
    if (!(session.header.frame_rate_hz > 0))
      throw WithFieldName(InputError(in.replay.files[0], "the session header has no frame rate"),
                          "input.replay.files");
    out->fps = session.header.frame_rate_hz;
  }
  // The skeleton and its rest pose come from one text: the session's, or the file's hierarchy
  // and first frame (which the recording then keeps).
  const bool recorded = !skeleton_bvh_text.empty();
  if (!recorded) {
    skeleton_bvh_text = HierarchyAndFirstFrame(
        WithField("skeleton.bvh", [&] { return ReadFileText(c.skeleton.bvh); }));
  }
  // Position channels that only repeat the offsets (WithoutOffsetPositions) are the same
  // skeleton: it binds to the models and rest poses of the usual layout.
  Bvh bvh = WithoutOffsetPositions(
      recorded ? ParseBvh(skeleton_bvh_text, in.replay.files[0] + " (skeleton)")
               : WithField("skeleton.bvh",
                           [&] { return ParseBvh(skeleton_bvh_text, c.skeleton.bvh); }));
  out->skeleton = std::move(bvh.skeleton);
  if (bvh.motion.num_frames > 0) out->rest_channels.assign(bvh.motion.frame(0), bvh.motion.frame(1));
  out->skeleton_bvh_text = skeleton_bvh_text;
  if (!out->keypoint_map_yaml.empty()) {
    out->keypoint_map = ParseKeypointMap(
        out->keypoint_map_yaml,
        in.source == SourceKind::kReplay ? in.replay.files[0] + " (keypoint map)" : *map_path,
        out->skeleton);
  } else {
    out->keypoint_map_yaml =
        WithField("skeleton.keypoint_map", [&] { return ReadFileText(*map_path); });
    out->keypoint_map = WithField("skeleton.keypoint_map", [&] {
      return ParseKeypointMap(out->keypoint_map_yaml, *map_path, out->skeleton);
    });
  }
  out->unit_m = UnitMetres(c.skeleton.units, out->keypoint_map.skeleton_unit_m);

  const KeypointLayout* layout = FindKeypointLayout(c.input.layout);
  if (layout == nullptr)  // a config's layout is checked; a session header's may be anything
    throw InputError(in.source == SourceKind::kReplay ? in.replay.files[0] : c.source,
                     "unknown keypoint layout '" + c.input.layout + "'");
  std::unique_ptr<SyntheticRig> synthetic;
  switch (in.source) {
    case SourceKind::kSynthetic:
      synthetic = WithField("input.synthetic",
                            [&] { return MakeSyntheticRig(in.synthetic, *map_path, RealtimeNs()); });
      out->rig = synthetic->rig();
      layout = &synthetic->layout();
      break;
    case SourceKind::kZmq:
      out->rig = WithField("input.calibration", [&] { return ReadCalibration(in.calibration); });
      for (size_t i = 0; i < in.zmq.cameras.size(); ++i)
        if (out->rig.Find(in.zmq.cameras[i].name) < 0)
          throw InputError(c.source, "field 'input.zmq.cameras[" + std::to_string(i) +
                                         "].name': camera '" + in.zmq.cameras[i].name +
                                         "' is not in " + in.calibration + " (cameras there: " +
                                         [&] {
                                           std::string names;
                                           for (const std::string& n : out->rig.Names())
                                             names += (names.empty() ? "" : ", ") + n;
                                           return names;
                                         }() +
                                         ")");
      break;
    case SourceKind::kOpenPose:
      out->rig = WithField("input.calibration", [&] { return ReadCalibration(in.calibration); });
      break;
    case SourceKind::kReplay:  // the session's rig, read above
    case SourceKind::kBvh:
      break;
  }
  // The stages use the rig exactly as a replay will read it back from a session header (the
  // file stores Rodrigues vectors, so rotations round-trip only to the last bit): live and
  // replayed runs then compute with the same numbers.
  out->recorded_rig = out->rig;
  if (in.source != SourceKind::kReplay) {
    SessionHeader h;
    h.rig = out->rig;
    pb::SessionHeader message;
    ToProto(h, &message);
    out->rig = FromProto(message, "rig").rig;
  }
  if (out->keypoint_map.layout != layout)
    throw InputError(c.source, "field 'skeleton.keypoint_map': the map is for " +
                                   out->keypoint_map.layout->name +
                                   " keypoints but the input delivers " + layout->name);
  if (out->rig.size() > 32) throw InputError(c.source, "the rig has more than 32 cameras");
  // The sources, on that rig (they keep a copy).
  switch (in.source) {
    case SourceKind::kSynthetic:
      out->source = std::make_unique<SyntheticSource>(in.synthetic, std::move(synthetic));
      out->fps = out->source->fps();
      break;
    case SourceKind::kZmq:
      out->fps = in.fps;  // CheckConfig: required
      out->source = std::make_unique<ZmqSource>(in.zmq, out->rig, *layout, out->fps);
      break;
    case SourceKind::kOpenPose:
      out->fps = in.openpose.fps;
      out->source = std::make_unique<OpenPoseSource>(in.openpose, out->rig, *layout);
      break;
    case SourceKind::kReplay:
      out->source = std::make_unique<ReplaySource>(in.replay, out->rig, *layout, out->fps);
      break;
    case SourceKind::kBvh:
      break;
  }
}

void BuildBvhInput(const Config& c, InputSetup* out) {
  Bvh clip = WithField("input.bvh.clip", [&] { return ReadBvhClip(c.input.bvh.clip); });
  out->skeleton = clip.skeleton;
  out->unit_m = UnitMetres(c.skeleton.units, 0.01);
  out->source = std::make_unique<BvhSource>(c.input.bvh, out->skeleton,
                                            std::move(clip.motion.values),
                                            clip.motion.frame_time_s, clip.motion.num_frames);
  out->fps = out->source->fps();
}

}  // namespace

InputSetup BuildInput(Config* config) {
  InputSetup input;
  if (config->input.source == SourceKind::kBvh)
    BuildBvhInput(*config, &input);
  else
    BuildCameraInput(config, &input);
  // A synthetic rig and a BVH clip deliver their own rate (the clip's times the playback speed):
  // input.fps may only repeat it, else the filters and the assembly would time a stream that
  // does not arrive.
  const SourceKind kind = config->input.source;
  if (config->input.fps > 0 && (kind == SourceKind::kSynthetic || kind == SourceKind::kBvh) &&
      std::abs(config->input.fps - input.fps) > 1e-6 * input.fps) {
    const char* name = kind == SourceKind::kBvh ? "bvh" : "synthetic";
    char message[320];
    std::snprintf(message, sizeof message,
                  "field 'input.fps': %g fps, but the %s source delivers %g fps (its clip's rate "
                  "times input.%s.speed when realtime); leave input.fps at 0 or set the speed",
                  config->input.fps, name, input.fps, name);
    throw InputError(config->source, message);
  }
  if (config->input.fps > 0) input.fps = config->input.fps;
  return input;
}

}  // namespace mocap
