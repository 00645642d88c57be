// Committed clips of the shared skeleton, for the denoise tests.
#pragma once

#include <string>

#include "ik/bvh.h"
#include "tests/ik/test_paths.h"

namespace mocap::test {

// 195 frames (train split of the shared data), 176 frames (test split), 90 frames (train).
inline const Bvh& WalkClip() {
  static const Bvh bvh = ReadBvh(ShippedDataPath("clips/walk_normal.bvh"));
  return bvh;
}
inline const Bvh& WaveClip() {
  static const Bvh bvh = ReadBvh(ShippedDataPath("clips/wave_both_hands.bvh"));
  return bvh;
}
inline const Bvh& TurnClip() {
  static const Bvh bvh = ReadBvh(DataPath("bvh/walk_turn_left_90f.bvh"));
  return bvh;
}

// The paper-noise model (the paper's reproduction; models/default.pt is the chain's).
inline std::string ShippedModelPath() { return std::string(MOCAP_MODELS_DIR) + "/paper.pt"; }

}  // namespace mocap::test
