#include "denoise/torch_module.h"

#include <gtest/gtest.h>

#include <cstdlib>
#include <fstream>
#include <string>

#include "denoise/streaming_denoiser.h"
#include "ik/input_error.h"
#include "tests/denoise/test_clips.h"

namespace mocap {
namespace {

// The first file this process maps whose path contains `name` ("" when none).
std::string MappedFile(const std::string& name) {
  std::ifstream maps("/proc/self/maps");
  std::string line;
  while (std::getline(maps, line)) {
    const size_t slash = line.find('/');
    if (slash != std::string::npos && line.find(name, slash) != std::string::npos)
      return line.substr(slash);
  }
  return "";
}

std::string LoadError(const std::vector<std::string>& candidates) {
  try {
    LoadTorchModule(candidates);
  } catch (const InputError& e) {
    return e.what();
  }
  return "no error";
}

TEST(TorchModuleCandidates, AnOverrideIsTheOnlyPlaceLooked) {
  EXPECT_EQ(TorchModuleCandidates("/opt/x/libmocap_torch.so", "/usr/bin"),
            std::vector<std::string>{"/opt/x/libmocap_torch.so"});
}

TEST(TorchModuleCandidates, NextToTheExecutableThenTheInstallLayoutThenTheBuildTree) {
  for (const char* unset : {static_cast<const char*>(nullptr), ""}) {
    const std::vector<std::string> paths = TorchModuleCandidates(unset, "/opt/mocapd/bin");
    ASSERT_GE(paths.size(), 3u);
    EXPECT_EQ(paths[0], "/opt/mocapd/bin/libmocap_torch.so");
    // bin/../<libdir>/mocapd/, normalised
    EXPECT_EQ(paths[1].rfind("/opt/mocapd/", 0), 0u) << paths[1];
    EXPECT_NE(paths[1].find("/mocapd/libmocap_torch.so"), std::string::npos) << paths[1];
    EXPECT_EQ(paths[1].find(".."), std::string::npos) << paths[1];
    // This build's module is among them, so build-tree programs find it from anywhere.
    bool found = false;
    for (const std::string& p : paths) found = found || std::ifstream(p).good();
    EXPECT_TRUE(found);
  }
}

TEST(LoadTorchModule, AMissingModuleNamesEveryPathTried) {
  const std::string error = LoadError({"/nonexistent/a/libmocap_torch.so", "/nonexistent/b.so"});
  EXPECT_NE(error.find("libmocap_torch.so: not found, tried /nonexistent/a/libmocap_torch.so, "
                       "/nonexistent/b.so"),
            std::string::npos)
      << error;
  EXPECT_NE(error.find("MOCAPD_TORCH_MODULE"), std::string::npos) << error;
}

TEST(LoadTorchModule, AFileThatIsNotTheModuleIsRefusedByName) {
  const std::string junk = ::testing::TempDir() + "/junk_module.so";
  std::ofstream(junk) << "not a shared object";
  std::string error = LoadError({"/nonexistent/first.so", junk});
  EXPECT_EQ(error.rfind(junk + ": cannot load the libtorch module", 0), 0u) << error;
  // A real shared library without the entry point (libstdc++, mapped by every test).
  const std::string library = MappedFile("libstdc++");
  ASSERT_FALSE(library.empty());
  error = LoadError({library});
  EXPECT_EQ(error, library + ": not a mocapd libtorch module (no mocap_torch_module)");
}

// Exits with 0 when libtorch is not mapped until the first model is loaded and SetTorchThreads
// before then is kept for it; the failed checks' bits otherwise.
[[noreturn]] void CheckLoadedOnlyByTheFirstModel() {
  // What a classical-filter daemon does: stream a clip through One Euro, set the threads.
  const Bvh& clip = test::WalkClip();
  StreamingConfig config;
  config.backend = StreamingConfig::Backend::kFilter;
  config.filter.kind = FilterKind::kOneEuro;
  config.lookahead = 0;
  config.max_subjects = 1;
  StreamingDenoiser denoiser(clip.skeleton, config);
  std::vector<double> channels(clip.motion.num_channels);
  int emitted = 0;
  for (int f = 0; f < clip.motion.num_frames; ++f) {
    const StreamInput in{
        StreamInputKind::kFrame,
        clip.motion.values.data() + static_cast<size_t>(f) * clip.motion.num_channels};
    StreamOutput out{channels.data()};
    denoiser.Push(Span<const StreamInput>(&in, 1), Span<StreamOutput>(&out, 1));
    emitted += out.ready ? 1 : 0;
  }
  if (emitted != clip.motion.num_frames) std::exit(32);
  SetTorchThreads(3);
  int code = 0;
  if (TorchModuleLoaded()) code |= 1;
  if (!MappedFile("libtorch").empty()) code |= 2;
  const DenoiserModel model = DenoiserModel::Load(test::ShippedModelPath());
  if (!TorchModuleLoaded()) code |= 4;
  if (MappedFile("libtorch").empty()) code |= 8;
  if (TorchThreads() != 3) code |= 16;
  std::exit(code);
}

// In a fresh process (the death test re-runs the binary for this test alone).
TEST(TorchModule, LoadedOnlyByTheFirstModel) {
  GTEST_FLAG_SET(death_test_style, "threadsafe");
  EXPECT_EXIT(CheckLoadedOnlyByTheFirstModel(), ::testing::ExitedWithCode(0), "");
}

}  // namespace
}  // namespace mocap
