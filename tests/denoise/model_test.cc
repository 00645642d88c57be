#include "denoise/model.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include "denoise/random.h"
#include "ik/input_error.h"
#include "tests/denoise/test_clips.h"

namespace mocap {
namespace {

ModelInfo SmallInfo(Arch arch, Representation rep = Representation::kEulerUnwrapped) {
  const ChannelLayout layout = ChannelLayout::FromSkeleton(test::WalkClip().skeleton);
  ModelInfo info;
  info.net = NetConfig::Default(arch);
  if (arch == Arch::kUnet1d) {
    info.net.widths = {32, 48};
    info.net.blocks = {1, 1};
  } else {
    info.net.widths = {8};
    info.net.blocks = {1, 1};
  }
  info.representation = rep;
  info.num_joints = layout.num_joints();
  info.layout_signature = layout.Signature();
  const int F = info.num_features();
  for (int f = 0; f < F; ++f) {
    info.feature_mean.push_back(0.5f * f);
    info.feature_std.push_back(1.0f + 0.1f * f);
  }
  return info;
}

std::vector<float> RandomWindows(const ModelInfo& info, int batch, uint64_t seed) {
  Rng rng(seed);
  std::vector<float> x(static_cast<size_t>(batch) * info.window * info.num_features());
  for (size_t i = 0; i < x.size(); ++i) {
    const int f = static_cast<int>(i % info.num_features());
    x[i] = static_cast<float>(info.feature_mean[f] + info.feature_std[f] * rng.Normal());
  }
  return x;
}

TEST(DenoiserModel, ANewNetworkStartsCloseToTheIdentity) {
  const ModelInfo info = SmallInfo(Arch::kUnet1d);
  const DenoiserModel model = DenoiserModel::Create(info, 1);
  EXPECT_GT(model.num_parameters(), 1000);
  EXPECT_GT(model.flops_per_window(), 1e5);
  const std::vector<float> x = RandomWindows(info, 2, 3);
  std::vector<float> y(x.size());
  model.Run(x.data(), 2, y.data(), DenoiserModel::Engine::kTorch);
  double max_change = 0;
  for (size_t i = 0; i < x.size(); ++i) {
    max_change = std::max(
        max_change,
        static_cast<double>(std::fabs(y[i] - x[i]) / info.feature_std[i % info.num_features()]));
  }
  EXPECT_LT(max_change, 1.0);  // the head starts small: corrections of a fraction of a std
}

TEST(DenoiserModel, SaveLoadRoundTripKeepsWeightsAndInfo) {
  for (const bool relative : {false, true}) {
    for (Arch arch : {Arch::kUnet1d, Arch::kResnet50}) {
      ModelInfo info = SmallInfo(arch, Representation::kRot6d);
      info.training_json = R"({"seed": 5, "note": "round trip"})";
      info.relative_input = relative;
      if (relative) info.relative_std.assign(info.num_features(), 0.25f);
      DenoiserModel model = DenoiserModel::Create(info, 42);
      const std::string path =
          ::testing::TempDir() + "/model_" + ArchName(arch) + (relative ? "_rel" : "") + ".pt";
      model.Save(path);
      const DenoiserModel loaded = DenoiserModel::Load(path);
      EXPECT_EQ(loaded.info().net.arch, arch);
      EXPECT_EQ(loaded.info().net.widths, info.net.widths);
      EXPECT_EQ(loaded.info().representation, Representation::kRot6d);
      EXPECT_EQ(loaded.info().layout_signature, info.layout_signature);
      EXPECT_EQ(loaded.info().feature_std, info.feature_std);
      EXPECT_NE(loaded.info().training_json.find("round trip"), std::string::npos);
      EXPECT_EQ(loaded.num_parameters(), model.num_parameters());
      const std::vector<float> x = RandomWindows(info, 3, 8);
      std::vector<float> a(x.size()), b(x.size());
      model.Run(x.data(), 3, a.data(), DenoiserModel::Engine::kTorch);
      loaded.Run(x.data(), 3, b.data(), DenoiserModel::Engine::kTorch);
      EXPECT_EQ(a, b) << ArchName(arch);
      EXPECT_EQ(loaded.info().relative_input, relative);
      EXPECT_EQ(loaded.info().relative_std, info.relative_std);
    }
  }
}

TEST(DenoiserModel, LoadingChecksTheFileAndTheSkeleton) {
  EXPECT_THROW(DenoiserModel::Load(::testing::TempDir() + "/missing.pt"), InputError);
  const std::string junk = ::testing::TempDir() + "/junk.pt";
  std::ofstream(junk) << "not a model";
  try {
    DenoiserModel::Load(junk);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("junk.pt"), std::string::npos);
  }
  const DenoiserModel model = DenoiserModel::Create(SmallInfo(Arch::kUnet1d), 1);
  EXPECT_NO_THROW(
      model.CheckLayout(ChannelLayout::FromSkeleton(test::TurnClip().skeleton), "turn"));
  const Bvh tiny = ReadBvh(test::DataPath("bvh/tiny.bvh"));
  try {
    model.CheckLayout(ChannelLayout::FromSkeleton(tiny.skeleton), "tiny.bvh");
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("does not match the model"), std::string::npos)
        << e.what();
  }
}

TEST(NetConfig, ChecksShapes) {
  NetConfig c = NetConfig::Default(Arch::kUnet1d);
  c.blocks.pop_back();
  EXPECT_THROW(c.Check(), InputError);
  NetConfig r = NetConfig::Default(Arch::kResnet50);
  EXPECT_EQ(r.blocks, (std::vector<int>{3, 4, 6, 3}));
  r.widths = {64, 128};
  EXPECT_THROW(r.Check(), InputError);
  EXPECT_EQ(ParseArch("resnet50"), Arch::kResnet50);
}

}  // namespace
}  // namespace mocap
