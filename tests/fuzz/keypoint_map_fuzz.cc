// libFuzzer target: keypoint-map YAML against the shipped skeleton; only InputError may escape
// (fuzz_check.h).
#include <cstddef>
#include <cstdint>
#include <string>

#include "ik/bvh.h"
#include "ik/keypoint_map.h"
#include "tests/fuzz/fuzz_check.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const mocap::Skeleton skeleton =
      mocap::ReadBvh(std::string(MOCAP_DATA_DIR) + "/clips/walk_normal.bvh").skeleton;
  mocap::fuzz::AcceptedOrInputError([&] {
    mocap::ParseKeypointMap(std::string(reinterpret_cast<const char*>(data), size), "fuzz.yaml",
                            skeleton);
  });
  return 0;
}
