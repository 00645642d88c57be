#include "denoise/fast_net.h"

#include <gtest/gtest.h>

#include <cmath>

#include "denoise/model.h"
#include "denoise/random.h"
#include "denoise/trainer.h"
#include "tests/denoise/test_clips.h"

namespace mocap {
namespace {

// FastNet (the streaming engine) must compute what libtorch computes, for any shape.
TEST(FastNet, MatchesLibtorchAndDoesNotDependOnTheBatch) {
  const ChannelLayout layout = ChannelLayout::FromSkeleton(test::WalkClip().skeleton);
  struct Shape {
    std::vector<int> widths, blocks;
    int window;
  };
  for (const Shape& shape :
       {Shape{{32, 48, 64}, {1, 0, 2}, 16}, Shape{{40}, {2}, 7}, Shape{{24, 32}, {1, 1}, 13}}) {
    // A fresh network's residual branches are zero; a few training steps make every weight
    // non-zero, so the comparison exercises every layer.
    TrainConfig config;
    config.net.widths = shape.widths;
    config.net.blocks = shape.blocks;
    config.windows.window = shape.window;
    config.epochs = 1;
    config.samples_per_epoch = 128;
    config.batch = 64;
    config.lr = 1e-2;
    config.val_windows = 8;
    config.threads = 1;
    config.out = ::testing::TempDir() + "/fast_net.pt";
    const MotionSet set =
        MotionSet::FromBvh({{"walk", test::WalkClip()}, {"wave", test::WaveClip()}});
    Train(config, set, set);
    const DenoiserModel model = DenoiserModel::Load(config.out);
    const ModelInfo& info = model.info();
    const int F = info.num_features(), T = info.window, batch = 3;
    Rng rng(4);
    std::vector<float> x(static_cast<size_t>(batch) * T * F);
    for (float& v : x) v = static_cast<float>(30.0 * rng.Normal());
    std::vector<float> torch_out(x.size()), fast_out(x.size()), single(static_cast<size_t>(T) * F);
    model.Run(x.data(), batch, torch_out.data(), DenoiserModel::Engine::kTorch);
    model.Run(x.data(), batch, fast_out.data(), DenoiserModel::Engine::kAuto);
    double max_diff = 0, max_correction = 0;
    for (size_t i = 0; i < x.size(); ++i) {
      max_diff = std::max(max_diff, static_cast<double>(std::fabs(torch_out[i] - fast_out[i])));
      max_correction =
          std::max(max_correction, static_cast<double>(std::fabs(torch_out[i] - x[i])));
    }
    EXPECT_LT(max_diff, 1e-3 * std::max(1.0, max_correction)) << shape.window;
    // The second window alone gives bit-identical output (replay determinism).
    model.Run(x.data() + T * F, 1, single.data(), DenoiserModel::Engine::kAuto);
    EXPECT_TRUE(std::equal(single.begin(), single.end(), fast_out.begin() + T * F));
  }
}

TEST(FastNet, MatchesATrainedNetwork) {
  // The shipped model has non-zero residual branches everywhere.
  const DenoiserModel model = DenoiserModel::Load(test::ShippedModelPath());
  const ModelInfo& info = model.info();
  const int F = info.num_features(), T = info.window;
  Rng rng(6);
  std::vector<float> x(static_cast<size_t>(2) * T * F), a(x.size()), b(x.size());
  for (size_t i = 0; i < x.size(); ++i) {
    const int f = static_cast<int>(i % F);
    x[i] = static_cast<float>(info.feature_mean[f] + info.feature_std[f] * rng.Normal());
  }
  model.Run(x.data(), 2, a.data(), DenoiserModel::Engine::kTorch);
  model.Run(x.data(), 2, b.data(), DenoiserModel::Engine::kAuto);
  for (size_t i = 0; i < x.size(); ++i) ASSERT_NEAR(a[i], b[i], 2e-3) << i;
}

}  // namespace
}  // namespace mocap
