// libFuzzer target: keypoint-map YAML against the shipped skeleton; only InputError may escape.
#include <cstddef>
#include <cstdint>
#include <string>

#include "ik/bvh.h"
#include "ik/input_error.h"
#include "ik/keypoint_map.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const mocap::Skeleton skeleton =
      mocap::ReadBvh(std::string(MOCAP_DATA_DIR) + "/clips/walk_normal.bvh").skeleton;
  try {
    mocap::ParseKeypointMap(std::string(reinterpret_cast<const char*>(data), size), "fuzz.yaml", skeleton);
  } catch (const mocap::InputError&) {
  }
  return 0;
}
