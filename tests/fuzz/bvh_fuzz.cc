// libFuzzer target: the BVH reader must reject any input with an InputError, never crash or
// throw anything else (fuzz_check.h), and whatever it accepts must survive a write -> read
// round trip, and read as a clip or be refused as one.
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "ik/bvh.h"
#include "tests/fuzz/fuzz_check.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  mocap::Bvh bvh;
  if (!mocap::fuzz::AcceptedOrInputError([&] { bvh = mocap::ParseBvh(text, "fuzz.bvh"); }))
    return 0;
  mocap::fuzz::MustNotThrow([&] {
    const mocap::Bvh back =
        mocap::ParseBvh(mocap::FormatBvh(bvh.skeleton, bvh.motion), "written.bvh");
    if (back.motion.values.size() != bvh.motion.values.size() ||
        back.skeleton.num_joints() != bvh.skeleton.num_joints()) {
      mocap::fuzz::Finding("the round trip changed the clip's size");
    }
  });
  mocap::Bvh clip;
  const bool is_clip =
      mocap::fuzz::AcceptedOrInputError([&] { clip = mocap::ParseBvhClip(text, "fuzz.bvh"); });
  if (is_clip != (bvh.motion.num_frames > 0)) mocap::fuzz::Finding("a clip is one with frames");
  if (is_clip && clip.motion.values.size() !=
                     static_cast<size_t>(clip.motion.num_frames) * clip.skeleton.num_channels())
    mocap::fuzz::Finding("a bound clip's values do not fill its channels");
  return 0;
}
