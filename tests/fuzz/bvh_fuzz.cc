// libFuzzer target: the BVH reader must reject any input with an InputError, never crash,
// and whatever it accepts must survive a write -> read round trip.
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "ik/bvh.h"
#include "ik/input_error.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  mocap::Bvh bvh;
  try {
    bvh = mocap::ParseBvh(text, "fuzz.bvh");
  } catch (const mocap::InputError&) {
    return 0;
  }
  const mocap::Bvh back = mocap::ParseBvh(mocap::FormatBvh(bvh.skeleton, bvh.motion), "written.bvh");
  if (back.motion.values.size() != bvh.motion.values.size() ||
      back.skeleton.num_joints() != bvh.skeleton.num_joints()) {
    __builtin_trap();
  }
  return 0;
}
