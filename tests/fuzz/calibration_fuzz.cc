// libFuzzer target: the Pose2Sim / anipose TOML calibration reader must reject any input with
// an InputError, never crash; whatever it accepts must be valid cameras that survive a
// write -> read round trip.
#include <cstddef>
#include <cstdint>
#include <string_view>

#include "capture/calibration.h"
#include "tests/fuzz/fuzz_check.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  mocap::Rig rig;
  if (!mocap::fuzz::AcceptedOrInputError(
          [&] { rig = mocap::ParseTomlCalibration(text, "fuzz.toml"); }))
    return 0;
  mocap::fuzz::MustNotThrow([&] {
    for (const mocap::Camera& c : rig.cameras) mocap::ValidateCamera(c, "accepted");
    const mocap::Rig back =
        mocap::ParseTomlCalibration(mocap::FormatPose2SimToml(rig), "written.toml");
    if (back.size() != rig.size()) __builtin_trap();
    for (int i = 0; i < rig.size(); ++i) {
      if (back.cameras[i].name != rig.cameras[i].name || back.cameras[i].fx != rig.cameras[i].fx)
        __builtin_trap();
    }
  });
  return 0;
}
