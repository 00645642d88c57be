// libFuzzer target: detector message bytes, as they come off the socket. Decoding never
// throws; an accepted frame names a rig camera and holds finite keypoints inside the image
// (give or take the margin); everything else is counted as dropped.
#include <cmath>
#include <cstddef>
#include <cstdint>

#include "capture/keypoint_message.h"
#include "capture/synthetic_rig.h"
#include "tests/fuzz/fuzz_check.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const mocap::Rig rig = [] {
    mocap::RingRigConfig config;
    config.num_cameras = 4;
    config.radius_m = 4.0;
    return mocap::MakeRingRig(config);
  }();
  static mocap::Keypoints2DDecoder decoder(
      rig, mocap::Halpe26(), mocap::DecoderOptions{2.0, [](const std::string&) {}, 1'000'000'000});
  static mocap::CameraFrame2D frame;
  const uint64_t before = decoder.stats().accepted + decoder.stats().total_dropped();
  bool accepted = false;  // Decode never throws, not even an InputError
  mocap::fuzz::MustNotThrow([&] { accepted = decoder.Decode(data, size, 0, &frame); });
  if (decoder.stats().accepted + decoder.stats().total_dropped() != before + 1) __builtin_trap();
  if (!accepted) return 0;
  if (frame.camera < 0 || frame.camera >= rig.size()) __builtin_trap();
  const mocap::Camera& cam = rig.cameras[frame.camera];
  for (const mocap::Keypoint2D& k : frame.keypoints) {
    if (!std::isfinite(k.x) || !std::isfinite(k.y) || !(k.confidence >= 0.0f)) __builtin_trap();
    if (k.detected() && !cam.InImage(k.x, k.y, 2.0)) __builtin_trap();
  }
  return 0;
}
