// libFuzzer target: the OpenPose JSON reader must reject any input with an InputError, never
// crash; what it accepts holds finite keypoints, missing ones with confidence 0.
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "capture/openpose_json.h"
#include "tests/fuzz/fuzz_check.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  mocap::CameraFrame2D frame;
  for (const mocap::KeypointLayout* layout : {&mocap::Body25(), &mocap::Halpe26()}) {
    if (!mocap::fuzz::AcceptedOrInputError(
            [&] { mocap::ParseOpenPoseJson(text, "fuzz.json", *layout, &frame); }))
      continue;
    if (frame.keypoints.size() != static_cast<size_t>(frame.num_people) * layout->size())
      __builtin_trap();
    for (const mocap::Keypoint2D& k : frame.keypoints) {
      if (!std::isfinite(k.x) || !std::isfinite(k.y) || !(k.confidence >= 0.0f)) __builtin_trap();
    }
  }
  return 0;
}
