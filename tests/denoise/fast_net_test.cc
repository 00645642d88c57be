#include "denoise/fast_net.h"

#include <gtest/gtest.h>

#include <cmath>
#include <functional>
#include <thread>

#include "denoise/model.h"
#include "denoise/random.h"
#include "denoise/trainer.h"
#include "tests/denoise/test_clips.h"

namespace mocap {
namespace {

// A small network trained for one short epoch on two clips, with `tweak` applied to the
// configuration: every weight moves, so engine comparisons exercise every layer.
DenoiserModel TinyTrained(const std::string& name,
                          const std::function<void(TrainConfig*)>& tweak) {
  TrainConfig config;
  config.net.widths = {24, 32};
  config.net.blocks = {1, 1};
  config.windows.window = 8;
  config.epochs = 1;
  config.samples_per_epoch = 256;
  config.batch = 64;
  config.lr = 1e-2;
  config.val_windows = 8;
  config.threads = 1;
  config.out = ::testing::TempDir() + "/" + name + ".pt";
  tweak(&config);
  const MotionSet set =
      MotionSet::FromBvh({{"walk", test::WalkClip()}, {"wave", test::WaveClip()}});
  Train(config, set, set);
  return DenoiserModel::Load(config.out);
}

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

// A bounded correction (max_correction) caps how far any feature moves, in both engines, and
// survives the model file; the same training without the bound moves features farther.
TEST(FastNet, ABoundedCorrectionMovesNoFeatureFartherThanItsBound) {
  auto train = [](double bound_deg) {
    return TinyTrained("fast_net_bounded",
                       [&](TrainConfig* c) { c->max_correction_deg = bound_deg; });
  };
  // Largest |output - input| of each engine on windows of gross noise.
  auto largest_moves = [](const DenoiserModel& model) {
    const int F = model.info().num_features(), T = model.info().window, batch = 4;
    Rng rng(5);
    std::vector<float> x(static_cast<size_t>(batch) * T * F);
    for (float& v : x) v = static_cast<float>(60.0 * rng.Normal());
    std::vector<float> torch_out(x.size()), fast_out(x.size());
    model.Run(x.data(), batch, torch_out.data(), DenoiserModel::Engine::kTorch);
    model.Run(x.data(), batch, fast_out.data(), DenoiserModel::Engine::kAuto);
    double torch_move = 0, fast_move = 0;
    for (size_t i = 0; i < x.size(); ++i) {
      torch_move = std::max(torch_move, static_cast<double>(std::fabs(torch_out[i] - x[i])));
      fast_move = std::max(fast_move, static_cast<double>(std::fabs(fast_out[i] - x[i])));
    }
    return std::make_pair(torch_move, fast_move);
  };
  const DenoiserModel free = train(0.0);
  EXPECT_EQ(free.info().max_correction, 0.0f);
  EXPECT_GT(largest_moves(free).first, 3.0);
  const DenoiserModel bounded = train(2.0);  // euler-unwrapped: the bound is in degrees
  EXPECT_FLOAT_EQ(bounded.info().max_correction, 2.0f);
  const auto [torch_move, fast_move] = largest_moves(bounded);
  EXPECT_LE(torch_move, 2.0 + 1e-4);
  EXPECT_LE(fast_move, 2.0 + 1e-4);
  EXPECT_NEAR(torch_move, fast_move, 1e-3);
  EXPECT_GT(torch_move, 0.5);  // the bound is reached for, not a network that does nothing
}

// Without the pose as context (relative-only input) the network sees only how the window
// moves: the same motion about another posture gets the same correction, in both engines.
// With the context it does not (the network knows the pose), which is what the test could miss.
TEST(FastNet, WithoutPoseContextTheCorrectionIgnoresThePosture) {
  auto train = [](bool context) {
    return TinyTrained("fast_net_context", [&](TrainConfig* c) { c->pose_context = context; });
  };
  // Largest change of the correction when every feature of the window is offset by 7.
  auto posture_effect = [](const DenoiserModel& model, DenoiserModel::Engine engine) {
    const int F = model.info().num_features(), T = model.info().window;
    Rng rng(6);
    std::vector<float> x(static_cast<size_t>(T) * F), shifted(x.size());
    for (float& v : x) v = static_cast<float>(20.0 * rng.Normal());
    for (size_t i = 0; i < x.size(); ++i) shifted[i] = x[i] + 7.0f;
    std::vector<float> out(x.size()), shifted_out(x.size());
    model.Run(x.data(), 1, out.data(), engine);
    model.Run(shifted.data(), 1, shifted_out.data(), engine);
    double change = 0, correction = 0;
    for (size_t i = 0; i < x.size(); ++i) {
      change = std::max(change, std::fabs((shifted_out[i] - shifted[i]) - (out[i] - x[i])) * 1.0);
      correction = std::max(correction, std::fabs(out[i] - x[i]) * 1.0);
    }
    EXPECT_GT(correction, 0.1);  // a network that corrects something
    return change;
  };
  const DenoiserModel motion_only = train(false);
  EXPECT_FALSE(motion_only.info().pose_context);
  EXPECT_LT(posture_effect(motion_only, DenoiserModel::Engine::kTorch), 1e-3);
  EXPECT_LT(posture_effect(motion_only, DenoiserModel::Engine::kAuto), 1e-3);
  const DenoiserModel with_pose = train(true);
  EXPECT_TRUE(with_pose.info().pose_context);
  EXPECT_GT(posture_effect(with_pose, DenoiserModel::Engine::kTorch), 1e-2);
  EXPECT_GT(posture_effect(with_pose, DenoiserModel::Engine::kAuto), 1e-2);
}

// A smoothed base (base_sigma_frames): rows of the smoother sum to 1 and spread about their
// frame; both engines add the network's correction to the same smoothed window.
TEST(FastNet, ASmoothedBaseIsTheSameInBothEngines) {
  const std::vector<float> identity = BaseSmoother(5, 0.0f);
  for (int t = 0; t < 5; ++t)
    for (int u = 0; u < 5; ++u) EXPECT_EQ(identity[t * 5 + u], t == u ? 1.0f : 0.0f);
  const std::vector<float> smooth = BaseSmoother(5, 1.0f);
  for (int t = 0; t < 5; ++t) {
    float sum = 0;
    for (int u = 0; u < 5; ++u) sum += smooth[t * 5 + u];
    EXPECT_NEAR(sum, 1.0f, 1e-6);
    EXPECT_LT(smooth[t * 5 + t], 0.7f);
    if (t > 0) {
      EXPECT_GT(smooth[t * 5 + t - 1], 0.1f);
    }
  }
  const DenoiserModel model = TinyTrained("fast_net_base", [](TrainConfig* c) {
    c->base_sigma_frames = 1.5f;
    c->pose_context = false;
  });
  EXPECT_FLOAT_EQ(model.info().base_sigma_frames, 1.5f);
  const int F = model.info().num_features(), T = model.info().window, batch = 2;
  Rng rng(7);
  std::vector<float> x(static_cast<size_t>(batch) * T * F);
  for (float& v : x) v = static_cast<float>(20.0 * rng.Normal());
  std::vector<float> torch_out(x.size()), fast_out(x.size());
  model.Run(x.data(), batch, torch_out.data(), DenoiserModel::Engine::kTorch);
  model.Run(x.data(), batch, fast_out.data(), DenoiserModel::Engine::kAuto);
  double max_diff = 0, max_move = 0;
  for (size_t i = 0; i < x.size(); ++i) {
    max_diff = std::max(max_diff, std::fabs(torch_out[i] - fast_out[i]) * 1.0);
    max_move = std::max(max_move, std::fabs(torch_out[i] - x[i]) * 1.0);
  }
  EXPECT_LT(max_diff, 1e-3 * std::max(1.0, max_move));
  EXPECT_GT(max_move, 5.0);  // white noise of 20 smoothed: the base moves it a lot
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

// A unet1d network with random weights, built directly (no libtorch), so every layer counts.
Unet1dSpec RandomSpec(const std::vector<int>& widths, int features, int window, uint64_t seed) {
  Rng rng(seed);
  auto conv = [&](int in, int out, int kernel, int stride, bool transpose) {
    ConvSpec c;
    c.in = in;
    c.out = out;
    c.kernel = kernel;
    c.stride = stride;
    c.transpose = transpose;
    c.weight.resize(static_cast<size_t>(in) * out * kernel);
    for (float& w : c.weight) w = static_cast<float>(rng.Normal() / std::sqrt(in * kernel));
    c.bias.resize(out);
    for (float& b : c.bias) b = static_cast<float>(0.1 * rng.Normal());
    return c;
  };
  Unet1dSpec spec;
  spec.features = features;
  spec.window = window;
  spec.widths = widths;
  const int levels = static_cast<int>(widths.size());
  spec.blocks.assign(levels, 1);
  spec.stem = conv(features, widths[0], 3, 1, false);
  spec.head = conv(widths[0], features, 1, 1, false);
  for (int l = 0; l < levels; ++l) {
    spec.encoder.push_back(
        {conv(widths[l], widths[l], 3, 1, false), conv(widths[l], widths[l], 3, 1, false)});
    if (l + 1 < levels) {
      spec.decoder.push_back(
          {conv(widths[l], widths[l], 3, 1, false), conv(widths[l], widths[l], 3, 1, false)});
      spec.down.push_back(conv(widths[l], widths[l + 1], 3, 2, false));
      spec.up.push_back(conv(widths[l + 1], widths[l], 2, 2, true));
    }
  }
  spec.mean.assign(features, 0.5f);
  spec.stddev.assign(features, 2.0f);
  return spec;
}

std::vector<float> RunOnAFreshThread(const FastNet& net, const std::vector<float>& x, int batch) {
  std::vector<float> y(x.size());
  std::thread([&] { net.Run(x.data(), batch, y.data()); }).join();
  return y;
}

// Two networks that agree in levels, window, features and first and last width but not in
// the inner width share the thread's scratch buffers: each must still compute what it computes
// on a thread of its own (the scratch was once kept for the other's inner width: wrong strides
// one way round, a buffer overrun the other).
TEST(FastNet, NetworksOfDifferentInnerWidthsShareAThread) {
  const int F = 10, T = 16, batch = 2;
  const FastNet wide(RandomSpec({16, 48, 16}, F, T, 1));
  const FastNet narrow(RandomSpec({16, 32, 16}, F, T, 2));
  Rng rng(3);
  std::vector<float> x(static_cast<size_t>(batch) * T * F);
  for (float& v : x) v = static_cast<float>(rng.Normal());
  const std::vector<float> wide_alone = RunOnAFreshThread(wide, x, batch);
  const std::vector<float> narrow_alone = RunOnAFreshThread(narrow, x, batch);
  ASSERT_NE(wide_alone, narrow_alone);
  // Wider first: the narrower network then ran on buffers with the wider one's row strides.
  std::vector<float> wide_first(x.size()), narrow_second(x.size());
  std::thread([&] {
    wide.Run(x.data(), batch, wide_first.data());
    narrow.Run(x.data(), batch, narrow_second.data());
  }).join();
  EXPECT_EQ(wide_first, wide_alone);
  EXPECT_EQ(narrow_second, narrow_alone);
  // Narrower first: the wider network then wrote past the narrower one's buffers.
  std::vector<float> narrow_first(x.size()), wide_second(x.size());
  std::thread([&] {
    narrow.Run(x.data(), batch, narrow_first.data());
    wide.Run(x.data(), batch, wide_second.data());
  }).join();
  EXPECT_EQ(narrow_first, narrow_alone);
  EXPECT_EQ(wide_second, wide_alone);
}

}  // namespace
}  // namespace mocap
