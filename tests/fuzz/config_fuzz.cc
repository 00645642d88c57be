// libFuzzer target: a whole daemon config, YAML -> ParseConfig (CheckConfig) -> BuildInput:
// every file it names is loaded (clips, skeleton, keypoint map, calibration, session files)
// and the source is built, as mocapd does before it starts; no thread runs, no socket opens.
// Only InputError may escape (fuzz_check.h). Relative paths resolve against tests/, where the
// seeds (corpus/config/) name the committed fixtures.
#include <spdlog/spdlog.h>

#include <cstddef>
#include <cstdint>
#include <string>

#include "service/config.h"
#include "service/input_setup.h"
#include "tests/fuzz/fuzz_check.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  static const bool quiet = [] {
    spdlog::set_level(spdlog::level::off);
    return true;
  }();
  (void)quiet;
  const std::string text(reinterpret_cast<const char*>(data), size);
  mocap::fuzz::AcceptedOrInputError([&] {
    mocap::Config config = mocap::ParseConfig(text, "fuzz.yaml", MOCAP_FUZZ_TESTS_DIR);
    const mocap::InputSetup input = mocap::BuildInput(&config);
    if (!input.source || !(input.fps > 0) || input.skeleton.num_joints() == 0)
      mocap::fuzz::Finding("an input built without a source, a rate or a skeleton");
  });
  return 0;
}
