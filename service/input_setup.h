// The daemon's input, built from a checked Config: every file the config names is loaded
// (clip, skeleton and rest pose, keypoint map, calibration, session files) and the source is
// made, but nothing runs and no socket opens. The daemon builds its stages on it; the config
// fuzz target (tests/fuzz/config_fuzz.cc) builds it from any YAML, without the stages.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "capture/calibration.h"
#include "ik/keypoint_map.h"
#include "ik/skeleton.h"
#include "service/config.h"
#include "service/sources/source.h"

namespace mocap {

struct InputSetup {
  Skeleton skeleton;
  std::vector<double> rest_channels;  // the skeleton file's first frame (empty: none)
  double unit_m = 0.01;               // the skeleton's length unit
  Rig rig;           // as the stages use it: read back from its session-file form
  Rig recorded_rig;  // as written into session headers
  KeypointMap keypoint_map;           // empty for the bvh source
  std::string keypoint_map_yaml;      // as written into session headers
  std::string skeleton_bvh_text;      // hierarchy, frame time and rest pose, likewise
  double fps = 0;                     // the stream's rate (input.fps when set)
  std::unique_ptr<Source> source;
};

// Throws InputError naming the field (or the file) at fault. A replay rewrites `config`: its
// files in the order they were written, the recording's keypoint layout and processing
// settings.
InputSetup BuildInput(Config* config);

}  // namespace mocap
