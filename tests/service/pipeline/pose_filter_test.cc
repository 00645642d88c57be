#include "service/pipeline/pose_filter.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <random>

#include "denoise/offline_filter.h"
#include "ik/bvh.h"
#include "ik/input_error.h"
#include "tests/ik/test_paths.h"
#include "tests/service/test_util.h"

namespace mocap {
namespace {

Bvh Clip() { return ReadBvh(test::DataPath("bvh/walk_turn_left_90f.bvh")); }

TEST(PoseFilter, NoneDelaysByTheLookaheadAndFlushes) {
  const Bvh bvh = Clip();
  FilterConfig config;
  config.kind = "none";
  config.lookahead = 3;
  PoseFilter filter(config, bvh.skeleton, 30);
  EXPECT_EQ(filter.lookahead(), 3);
  const int n = bvh.skeleton.num_channels();
  std::vector<double> out(n);
  bool valid;
  int64_t index;
  std::vector<int64_t> emitted;
  for (int f = 0; f < 10; ++f) {
    if (filter.Push(bvh.motion.frame(f), true, false, out.data(), &valid, &index)) {
      emitted.push_back(index);
      EXPECT_TRUE(valid);
      // "none": every channel passes unchanged.
      for (int c = 0; c < n; ++c)
        EXPECT_NEAR(out[c], bvh.motion.frame(static_cast<int>(index))[c], 1e-9);
    }
  }
  EXPECT_EQ(filter.waiting(), 3);
  while (filter.Flush(out.data(), &valid, &index)) emitted.push_back(index);
  EXPECT_EQ(emitted, (std::vector<int64_t>{0, 1, 2, 3, 4, 5, 6, 7, 8, 9}));
}

TEST(PoseFilter, ASegmentShorterThanTheLookaheadStillFlushesEveryFrame) {
  const Bvh bvh = Clip();
  for (const char* kind : {"none", "gaussian"}) {
    FilterConfig config;
    config.kind = kind;
    config.lookahead = 8;
    PoseFilter filter(config, bvh.skeleton, 30);
    const int n = bvh.skeleton.num_channels();
    std::vector<double> out(n);
    bool valid;
    int64_t index;
    for (int f = 0; f < 3; ++f)
      ASSERT_FALSE(filter.Push(bvh.motion.frame(f), true, false, out.data(), &valid, &index));
    std::vector<int64_t> flushed;
    while (filter.Flush(out.data(), &valid, &index)) {
      EXPECT_TRUE(valid);
      flushed.push_back(index);
    }
    EXPECT_EQ(flushed, (std::vector<int64_t>{0, 1, 2})) << kind;
    EXPECT_EQ(filter.waiting(), 0);
  }
}

TEST(PoseFilter, OneEuroSmoothsNoisyRotations) {
  const Bvh bvh = Clip();
  FilterConfig config;
  config.kind = "one_euro";
  config.min_cutoff_hz = 1.5;
  config.beta = 0.3;
  PoseFilter filter(config, bvh.skeleton, 30);
  const int n = bvh.skeleton.num_channels();
  std::mt19937 rng(3);
  std::normal_distribution<double> noise(0.0, 3.0);
  const std::vector<int> rotations = bvh.skeleton.RotationChannelIndices();
  std::vector<double> in(n), out(n);
  bool valid;
  int64_t index;
  double raw = 0, filtered = 0;
  for (int f = 0; f < bvh.motion.num_frames; ++f) {
    const double* clean = bvh.motion.frame(f);
    std::copy(clean, clean + n, in.begin());
    for (int c : rotations) in[c] += noise(rng);
    ASSERT_TRUE(filter.Push(in.data(), true, false, out.data(), &valid, &index));
    ASSERT_EQ(index, f);
    if (f < 10) continue;
    for (int c : rotations) {
      raw += std::pow(in[c] - clean[c], 2);
      filtered += std::pow(out[c] - clean[c], 2);
    }
  }
  EXPECT_LT(filtered, 0.7 * raw);
}

// The root's translation goes through a filter that uses the lookahead: a performer walking
// at 1 m/s comes out where it is, with less noise, not behind (a causal One Euro on the root
// trailed it by about 2 cm).
TEST(PoseFilter, TheRootFollowsAWalkingPerformerWithoutLag) {
  const Bvh bvh = Clip();
  const int n = bvh.skeleton.num_channels();
  const std::vector<int> rotations = bvh.skeleton.RotationChannelIndices();
  std::vector<int> positions;
  for (int c = 0; c < n; ++c) {
    if (std::find(rotations.begin(), rotations.end(), c) == rotations.end()) positions.push_back(c);
  }
  ASSERT_FALSE(positions.empty());
  for (const char* kind : {"gaussian", "butterworth", "savgol", "one_euro"}) {
    FilterConfig config;
    config.kind = kind;
    config.lookahead = 4;
    PoseFilter filter(config, bvh.skeleton, 30);
    std::mt19937 rng(5);
    std::normal_distribution<double> noise(0.0, 1.0);  // cm
    std::vector<std::vector<double>> clean;
    std::vector<double> in(n), out(n);
    bool valid;
    int64_t index;
    double raw = 0, filtered = 0;
    int counted = 0;
    auto score = [&](int64_t f) {
      if (f < 15 || f >= bvh.motion.num_frames - 4) return;  // settled, with its lookahead
      for (int c : positions) filtered += std::abs(out[c] - clean[f][c]);
      ++counted;
    };
    for (int f = 0; f < bvh.motion.num_frames; ++f) {
      clean.emplace_back(bvh.motion.frame(f), bvh.motion.frame(f) + n);
      clean.back()[positions[0]] += 100.0 * f / 30.0;  // 100 cm/s along the first axis
      in = clean.back();
      for (int c : positions) {
        const double e = noise(rng);
        in[c] += e;
        if (f >= 15 && f < bvh.motion.num_frames - 4) raw += std::abs(e);
      }
      if (filter.Push(in.data(), true, false, out.data(), &valid, &index)) score(index);
    }
    while (filter.Flush(out.data(), &valid, &index)) score(index);
    ASSERT_GT(counted, 50) << kind;
    EXPECT_LT(filtered, 0.8 * raw) << kind << ": root error " << filtered / counted
                                   << " cm per frame, noise " << raw / counted;
  }
}

TEST(PoseFilter, LostFramesHoldTheLastPoseAndResetsStartOver) {
  const Bvh bvh = Clip();
  FilterConfig config;
  config.kind = "none";
  config.lookahead = 2;
  PoseFilter filter(config, bvh.skeleton, 30);
  const int n = bvh.skeleton.num_channels();
  std::vector<double> out(n);
  bool valid;
  int64_t index;
  std::vector<std::pair<int64_t, bool>> emitted;
  std::vector<std::vector<double>> poses;
  for (int f = 0; f < 12; ++f) {
    const bool lost = f == 5;
    const bool reset = f == 8;
    if (filter.Push(bvh.motion.frame(f), !lost, reset, out.data(), &valid, &index)) {
      emitted.emplace_back(index, valid);
      poses.push_back(out);
    }
  }
  // Frames 0-5 come out, 5 invalid; the reset at 8 discards the frames still waiting (6, 7);
  // then 8 and 9 (10 and 11 wait for their lookahead).
  EXPECT_EQ(emitted, (std::vector<std::pair<int64_t, bool>>{
                         {0, true}, {1, true}, {2, true}, {3, true}, {4, true}, {5, false},
                         {8, true}, {9, true}}));
  ASSERT_EQ(poses.size(), emitted.size());
  for (size_t e = 0; e < emitted.size(); ++e) {
    // "none" passes every solved frame unchanged; the lost frame 5 holds frame 4's pose.
    const int64_t i = emitted[e].first;
    const double* expected = bvh.motion.frame(static_cast<int>(i == 5 ? 4 : i));
    for (int c = 0; c < n; ++c)
      ASSERT_NEAR(poses[e][c], expected[c], 1e-9) << "frame " << i << " channel " << c;
  }
  // And frame 4's pose is not frame 5's: holding it is visible.
  double differ = 0;
  for (int c = 0; c < n; ++c)
    differ = std::max(differ, std::abs(bvh.motion.frame(4)[c] - bvh.motion.frame(5)[c]));
  EXPECT_GT(differ, 1e-3);
}

// filter.lookahead_ms is one delay for every rate: 4 frames at 30 fps, 16 at 120; beyond 63
// frames it is refused by name.
TEST(PoseFilter, ALookaheadInMillisecondsIsTheSameTimeAtEveryRate) {
  const Bvh bvh = Clip();
  FilterConfig config;
  config.kind = "butterworth";
  config.lookahead = 2;
  config.lookahead_ms = 133.3;
  EXPECT_EQ(PoseFilter(config, bvh.skeleton, 30).lookahead(), 4);
  EXPECT_EQ(PoseFilter(config, bvh.skeleton, 60).lookahead(), 8);
  EXPECT_EQ(PoseFilter(config, bvh.skeleton, 120).lookahead(), 16);
  config.lookahead_ms.reset();
  EXPECT_EQ(PoseFilter(config, bvh.skeleton, 120).lookahead(), 2);
  config.lookahead_ms = 600;  // 72 frames at 120 fps
  try {
    PoseFilter filter(config, bvh.skeleton, 120);
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("filter.lookahead_ms"), std::string::npos) << e.what();
  }
}

// The time spread (seconds) of a filter's response to a 10 degree step in one rotation channel
// at `fps`: the standard deviation of when the output moves, weighted by how much it moves.
double StepResponseWidthS(const FilterConfig& config, double fps) {
  const Bvh bvh = Clip();
  PoseFilter filter(config, bvh.skeleton, fps);
  const int channel = bvh.skeleton.channels(bvh.skeleton.Find("UpperArm_L")).rotation[0];
  const int n = bvh.skeleton.num_channels();
  const int frames = static_cast<int>(2 * fps);
  std::vector<double> in(bvh.motion.frame(0), bvh.motion.frame(0) + n), out(n);
  std::vector<double> value(frames, 0.0);
  bool valid;
  int64_t index;
  auto take = [&] { value[static_cast<size_t>(index)] = out[channel]; };
  for (int f = 0; f < frames; ++f) {
    in[channel] = bvh.motion.frame(0)[channel] + (f >= frames / 2 ? 10.0 : 0.0);
    if (filter.Push(in.data(), true, false, out.data(), &valid, &index)) take();
  }
  while (filter.Flush(out.data(), &valid, &index)) take();
  double sum = 0, mean = 0, spread = 0;
  for (int f = 1; f < frames; ++f) {
    const double moved = std::abs(value[f] - value[f - 1]);
    sum += moved;
    mean += moved * f / fps;
  }
  mean /= sum;
  for (int f = 1; f < frames; ++f) {
    const double t = f / fps - mean;
    spread += std::abs(value[f] - value[f - 1]) * t * t;
  }
  return std::sqrt(spread / sum);
}

TEST(PoseFilter, TheShippedFiltersInFramesSpanTheSameTimeAtEveryRate) {
  // The shipped Gaussian and Savitzky–Golay were tuned at 30 fps, in frames of it: at 120 fps
  // their widths are scaled to the stream's frames, so they smooth over the same time (they
  // used to be four times narrower there). Butterworth is in Hz, and was right already.
  for (const char* kind : {"gaussian", "savgol", "butterworth"}) {
    FilterConfig config;
    config.kind = kind;
    config.lookahead_ms = 133.3;  // 4 frames at 30 fps, 16 at 120
    const double at_30 = StepResponseWidthS(config, 30), at_120 = StepResponseWidthS(config, 120);
    EXPECT_GT(at_30, 0.005) << kind;  // a filter that smooths at all
    EXPECT_NEAR(at_120 / at_30, 1.0, 0.25) << kind << ": " << at_30 << " s at 30 fps, " << at_120
                                           << " s at 120";
  }
  // Parameters given in the config are frames of the stream, as they say.
  FilterConfig given;
  given.kind = "gaussian";
  given.lookahead_ms = 133.3;
  given.sigma_frames = 2.0;
  EXPECT_NEAR(StepResponseWidthS(given, 120) / StepResponseWidthS(given, 30), 0.25, 0.08);
}

// The clip's channels with 3 degrees of Gaussian noise (seed 3) on every rotation.
std::vector<double> NoisyRotations(const Bvh& bvh) {
  const int n = bvh.skeleton.num_channels();
  std::vector<double> noisy(bvh.motion.values.begin(), bvh.motion.values.end());
  std::mt19937 rng(3);
  std::normal_distribution<double> degrees(0.0, 3.0);
  for (int f = 0; f < bvh.motion.num_frames; ++f)
    for (int i : bvh.skeleton.RotationChannelIndices())
      noisy[static_cast<size_t>(f) * n + i] += degrees(rng);
  return noisy;
}

// Every frame of `noisy` through the filter of `config` at 30 fps, each pushed with the
// reprojection error `noise_px`: the output per input index.
std::vector<std::vector<double>> Filtered(const FilterConfig& config, const Bvh& bvh,
                                          const std::vector<double>& noisy, double noise_px) {
  PoseFilter filter(config, bvh.skeleton, 30);
  EXPECT_EQ(filter.lookahead(), config.lookahead);
  const int n = bvh.skeleton.num_channels(), frames = bvh.motion.num_frames;
  std::vector<std::vector<double>> out(frames);
  std::vector<double> frame(n);
  bool valid;
  int64_t index;
  for (int f = 0; f < frames; ++f) {
    if (filter.Push(noisy.data() + static_cast<size_t>(f) * n, true, false, frame.data(), &valid,
                    &index, noise_px))
      out[index] = frame;
  }
  while (filter.Flush(frame.data(), &valid, &index)) out[index] = frame;
  return out;
}

FilterConfig ModelFilter(int lookahead) {
  FilterConfig config;
  config.kind = "model";
  config.model = std::string(MOCAP_SOURCE_DIR) + "/models/default.pt";
  config.lookahead = lookahead;
  return config;
}

// The clip with 3 degrees of noise on its rotations (NoisyRotations) through a model filter at
// lookahead 4 with the gate's ends `low_px`, `high_px`.
std::vector<std::vector<double>> GatedModel(const Bvh& bvh, const std::vector<double>& noisy,
                                            double low_px, double high_px, double noise_px) {
  FilterConfig config = ModelFilter(4);
  config.noise_gate_low_px = low_px;
  config.noise_gate_high_px = high_px;
  return Filtered(config, bvh, noisy, noise_px);
}

TEST(PoseFilter, TheModelsNoiseGateLeavesACleanCaptureAloneAndANoisyOneToTheNetwork) {
  const Bvh bvh = Clip();
  const int n = bvh.skeleton.num_channels(), frames = bvh.motion.num_frames;
  const std::vector<double> noisy = NoisyRotations(bvh);
  const auto network = GatedModel(bvh, noisy, 0, 0, 1.0);  // no gate
  const auto clean = GatedModel(bvh, noisy, 2.5, 5.0, 1.0);
  const auto noisy_capture = GatedModel(bvh, noisy, 2.5, 5.0, 8.0);
  const auto unmeasured = GatedModel(bvh, noisy, 2.5, 5.0, -1.0);
  const auto half = GatedModel(bvh, noisy, 2.5, 5.0, 3.75);
  double moved = 0;
  for (int f = 0; f < frames; ++f) {
    ASSERT_EQ(static_cast<int>(network[f].size()), n) << "frame " << f;
    for (int i = 0; i < n; ++i) {
      const double input = noisy[static_cast<size_t>(f) * n + i];
      moved = std::max(moved, std::abs(network[f][i] - input));
      // 1 px, below the gate: the input, untouched; 8 px, above: the network's; no measure:
      // the network's; 3.75 px, half way: half of the network's correction.
      EXPECT_NEAR(clean[f][i], input, 1e-9) << "frame " << f << ", channel " << i;
      EXPECT_NEAR(noisy_capture[f][i], network[f][i], 1e-9);
      EXPECT_NEAR(unmeasured[f][i], network[f][i], 1e-9);
      EXPECT_NEAR(half[f][i], input + 0.5 * std::remainder(network[f][i] - input, 360.0), 1e-6)
          << "frame " << f << ", channel " << i;
    }
  }
  EXPECT_GT(moved, 1.0);  // the network does correct this input: the gate has work to do
}

// The gate's high end is noise_gate_high_px with a lookahead and noise_gate_causal_high_px at
// lookahead 0: at 3.75 px the default gate (2.5..3.5, 2.5..5 at L = 0) gives the network all
// of its correction at L = 4, half of it at L = 0.
TEST(PoseFilter, TheNoiseGatesHighEndAtLookaheadZeroIsTheCausalOne) {
  const Bvh bvh = Clip();
  const int n = bvh.skeleton.num_channels(), frames = bvh.motion.num_frames;
  const std::vector<double> noisy = NoisyRotations(bvh);
  EXPECT_EQ(FilterConfig{}.NoiseGateHighPx(4), 3.5);
  EXPECT_EQ(FilterConfig{}.NoiseGateHighPx(0), 5.0);
  auto ungated = [](FilterConfig c) {
    c.noise_gate_low_px = c.noise_gate_high_px = c.noise_gate_causal_high_px = 0;
    return c;
  };
  const auto network4 = Filtered(ungated(ModelFilter(4)), bvh, noisy, 3.75);
  const auto gated4 = Filtered(ModelFilter(4), bvh, noisy, 3.75);
  const auto network0 = Filtered(ungated(ModelFilter(0)), bvh, noisy, 3.75);
  const auto gated0 = Filtered(ModelFilter(0), bvh, noisy, 3.75);
  double moved = 0;
  for (int f = 0; f < frames; ++f) {
    for (int i = 0; i < n; ++i) {
      const double input = noisy[static_cast<size_t>(f) * n + i];
      moved = std::max(moved, std::abs(network0[f][i] - input));
      ASSERT_NEAR(gated4[f][i], network4[f][i], 1e-9) << "frame " << f << ", channel " << i;
      ASSERT_NEAR(gated0[f][i], input + 0.5 * std::remainder(network0[f][i] - input, 360.0), 1e-6)
          << "frame " << f << ", channel " << i;
    }
  }
  EXPECT_GT(moved, 1.0);
}

// Mean |second difference| of the rotation channels over the frames.
double Jitter(const Skeleton& skeleton, const std::vector<std::vector<double>>& frames) {
  double sum = 0;
  int count = 0;
  for (size_t f = 2; f < frames.size(); ++f)
    for (int i : skeleton.RotationChannelIndices())
      sum += std::abs(frames[f][i] - 2 * frames[f - 1][i] + frames[f - 2][i]), ++count;
  return sum / count;
}

TEST(PoseFilter, TheModelsSmoothingReachIsTakenFromTheLookahead) {
  FilterConfig config;
  config.smoothing_ms = 50;
  EXPECT_EQ(SmoothingFrames(config, 8, 30), 2);  // 1.5 frames, rounded
  EXPECT_EQ(SmoothingFrames(config, 12, 30), 2);
  EXPECT_EQ(SmoothingFrames(config, 7, 30), 0);  // the network keeps 3/4 of it or more
  EXPECT_EQ(SmoothingFrames(config, 4, 30), 0);
  EXPECT_EQ(SmoothingFrames(config, 0, 30), 0);
  EXPECT_EQ(SmoothingFrames(config, 32, 120), 6);  // the same time at 120 fps
  EXPECT_EQ(SmoothingFrames(config, 23, 120), 0);
  config.smoothing_ms = 0;
  EXPECT_EQ(SmoothingFrames(config, 8, 30), 0);
}

// The smoother is the Butterworth tuned on the chain's output at its lookahead, in time: 2
// frames at 30 fps and 4 at 60 take the same entry (models/filters-pipeline.json).
TEST(PoseFilter, TheModelsSmootherIsTheChainTunedButterworth) {
  const FilterParams at30 = SmoothingFilter(2, 30);
  EXPECT_EQ(at30.kind, FilterKind::kButterworth);
  EXPECT_EQ(at30.order, 2);
  EXPECT_DOUBLE_EQ(at30.cutoff_hz, 5.0);
  const FilterParams at60 = SmoothingFilter(4, 60);
  EXPECT_EQ(at60.order, at30.order);
  EXPECT_DOUBLE_EQ(at60.cutoff_hz, at30.cutoff_hz);
  EXPECT_DOUBLE_EQ(SmoothingFilter(8, 30).cutoff_hz, 4.0);  // the entry tuned for 8 frames
}

// filter.smoothing_ms: the network's output through a Butterworth inside the same lookahead. The
// delay and the frames that come out (with their validity, through a lost frame, a reset and
// the flush at the end) are those without it; the motion is steadier; and the noise gate,
// last, still hands a clean capture back untouched.
TEST(PoseFilter, TheModelsSmoothingKeepsTheDelayAndEveryFrameAndSteadiesTheMotion) {
  const Bvh bvh = Clip();
  const int n = bvh.skeleton.num_channels(), frames = bvh.motion.num_frames;
  const std::vector<double> noisy = NoisyRotations(bvh);
  auto run = [&](double smoothing_ms, std::vector<std::vector<double>>* poses) {
    FilterConfig config;
    config.kind = "model";
    config.model = std::string(MOCAP_SOURCE_DIR) + "/models/default.pt";
    config.lookahead = 8;
    config.noise_gate_low_px = config.noise_gate_high_px = 0;
    config.smoothing_ms = smoothing_ms;
    config.ensemble_sigma_ms = 0;  // the network alone against it
    PoseFilter filter(config, bvh.skeleton, 30);
    EXPECT_EQ(filter.lookahead(), 8);
    std::vector<double> frame(n);
    bool valid;
    int64_t index;
    std::vector<std::pair<int64_t, bool>> emitted;
    auto keep = [&] {
      emitted.emplace_back(index, valid);
      if (poses && index < 40) poses->push_back(frame);
    };
    for (int f = 0; f < frames; ++f) {
      const bool lost = f == 12, reset = f == 40;
      if (reset) {
        while (filter.Flush(frame.data(), &valid, &index)) keep();
      }
      if (filter.Push(noisy.data() + static_cast<size_t>(f) * n, !lost, reset, frame.data(), &valid,
                      &index))
        keep();
      if (f >= 48) {  // the lookahead filled again after the reset
        EXPECT_EQ(filter.waiting(), 8) << "frame " << f;
      }
    }
    while (filter.Flush(frame.data(), &valid, &index)) keep();
    EXPECT_EQ(filter.waiting(), 0);
    return emitted;
  };
  std::vector<std::vector<double>> plain, smoothed;
  const auto plain_frames = run(0, &plain);
  const auto smoothed_frames = run(50, &smoothed);
  ASSERT_EQ(plain_frames.size(), static_cast<size_t>(frames));
  EXPECT_EQ(smoothed_frames, plain_frames);
  EXPECT_FALSE(smoothed_frames[12].second);
  EXPECT_LT(Jitter(bvh.skeleton, smoothed), 0.8 * Jitter(bvh.skeleton, plain));
  // The gate comes last: a clean capture (1 px) is its input, smoothing or not.
  FilterConfig gated = ModelFilter(8);
  gated.smoothing_ms = 50;
  const auto clean = Filtered(gated, bvh, noisy, 1.0);
  for (int f = 0; f < frames; ++f) {
    for (int i = 0; i < n; ++i)
      ASSERT_NEAR(clean[f][i], noisy[static_cast<size_t>(f) * n + i], 1e-9) << f << ", " << i;
  }
}

// filter.ensemble_sigma_ms: where the smoothing is off (L = 4 here), each network frame is
// blended with its neighbours' inside the lookahead: the delay and the frames are those
// without it, the motion steadier. Where the smoothing is on (L = 8) or there is no lookahead
// (L = 0) it does nothing.
TEST(PoseFilter, TheModelsBlendOfNeighbouringFramesSteadiesTheMotionWithoutDelay) {
  const Bvh bvh = Clip();
  const int frames = bvh.motion.num_frames;
  const std::vector<double> noisy = NoisyRotations(bvh);
  auto run = [&](int lookahead, double sigma_ms) {
    FilterConfig config = ModelFilter(lookahead);
    config.noise_gate_low_px = config.noise_gate_high_px = config.noise_gate_causal_high_px = 0;
    config.ensemble_sigma_ms = sigma_ms;
    EXPECT_EQ(PoseFilter(config, bvh.skeleton, 30).lookahead(), lookahead);
    return Filtered(config, bvh, noisy, 8.0);
  };
  const auto plain = run(4, 0), blended = run(4, 20);
  ASSERT_EQ(blended.size(), static_cast<size_t>(frames));
  EXPECT_LT(Jitter(bvh.skeleton, blended), 0.95 * Jitter(bvh.skeleton, plain));  // 0.91x
  double moved = 0;
  for (int f = 0; f < frames; ++f)
    for (size_t i = 0; i < plain[f].size(); ++i)
      moved = std::max(moved, std::abs(std::remainder(blended[f][i] - plain[f][i], 360.0)));
  EXPECT_LT(moved, 10.0) << "degrees: a blend of neighbours, not another motion";
  for (int lookahead : {0, 8}) {
    const auto off = run(lookahead, 0), on = run(lookahead, 20);
    for (int f = 0; f < frames; ++f)
      for (size_t i = 0; i < off[f].size(); ++i)
        ASSERT_EQ(on[f][i], off[f][i]) << "L " << lookahead << ", frame " << f << ", " << i;
  }
}

// Offline, the model's output is smoothed over the whole take by the shipped zero-phase
// Butterworth, and only then gated: a clean capture still comes out as it went in.
TEST(FilterWholeTake, TheModelsOutputIsSmoothedBothWaysBeforeTheGate) {
  const Bvh bvh = Clip();
  const int n = bvh.skeleton.num_channels(), frames = bvh.motion.num_frames;
  const std::vector<double> noisy = NoisyRotations(bvh);
  FilterConfig unblended = ModelFilter(4);
  unblended.noise_gate_low_px = unblended.noise_gate_high_px = 0;
  unblended.ensemble_sigma_ms = 0;  // offline, the zero-phase pass smooths instead
  const std::vector<std::vector<double>> streaming = Filtered(unblended, bvh, noisy, 8.0);
  FilterConfig config;
  config.kind = "model";
  config.model = std::string(MOCAP_SOURCE_DIR) + "/models/default.pt";
  config.lookahead = 4;
  const std::vector<uint8_t> valid(frames, 1);
  auto whole = [&](double low_px, double high_px, double noise_px) {
    config.noise_gate_low_px = low_px;
    config.noise_gate_high_px = high_px;
    const WholeTake take = FilterWholeTake(config, bvh.skeleton, 30, noisy, valid,
                                           std::vector<double>(frames, noise_px));
    EXPECT_EQ(take.valid, valid);
    std::vector<std::vector<double>> out(frames);
    for (int f = 0; f < frames; ++f)
      out[f].assign(take.channels.begin() + f * n, take.channels.begin() + (f + 1) * n);
    return out;
  };
  // No gate: the streaming output, filtered zero-phase.
  std::vector<double> expected;
  for (const std::vector<double>& frame : streaming)
    expected.insert(expected.end(), frame.begin(), frame.end());
  ZeroPhaseTakeRot6d(ShippedZeroPhase(), bvh.skeleton, 30, valid, &expected);
  const std::vector<std::vector<double>> ungated = whole(0, 0, 8.0);
  for (int f = 0; f < frames; ++f)
    for (int i = 0; i < n; ++i)
      ASSERT_NEAR(ungated[f][i], expected[static_cast<size_t>(f) * n + i], 1e-9) << f << ", " << i;
  EXPECT_LT(Jitter(bvh.skeleton, ungated), 0.5 * Jitter(bvh.skeleton, streaming));
  // A noisy capture (8 px) gets it all; a clean one (1 px) keeps its fit, untouched.
  const std::vector<std::vector<double>> noisy_capture = whole(2.5, 5.0, 8.0);
  const std::vector<std::vector<double>> clean = whole(2.5, 5.0, 1.0);
  for (int f = 0; f < frames; ++f) {
    for (int i = 0; i < n; ++i) {
      EXPECT_NEAR(std::remainder(noisy_capture[f][i] - ungated[f][i], 360.0), 0.0, 1e-9);
      EXPECT_NEAR(clean[f][i], noisy[static_cast<size_t>(f) * n + i], 1e-9);
    }
  }
}

TEST(FilterWholeTake, ZeroPhaseIsTheShippedButterworthAndAClassicalFilterStreams) {
  const Bvh bvh = Clip();
  const int n = bvh.skeleton.num_channels(), frames = bvh.motion.num_frames;
  std::vector<uint8_t> valid(frames, 1);
  valid[20] = 0;
  FilterConfig config;
  config.kind = kZeroPhaseFilterName;
  const WholeTake zero_phase = FilterWholeTake(config, bvh.skeleton, 30, bvh.motion.values, valid,
                                               std::vector<double>(frames, 3.0));
  std::vector<double> expected = bvh.motion.values;
  ZeroPhaseTake(ShippedZeroPhase(), bvh.skeleton, 30, valid, &expected);
  EXPECT_EQ(zero_phase.channels, expected);
  EXPECT_EQ(zero_phase.valid, valid);
  // Any other kind is PoseFilter's output, flushed: "none" passes every frame as it is.
  config.kind = "none";
  config.lookahead = 3;
  const WholeTake none = FilterWholeTake(config, bvh.skeleton, 30, bvh.motion.values, valid,
                                         std::vector<double>(frames, 3.0));
  EXPECT_EQ(none.valid, valid);
  for (int f = 0; f < frames; ++f) {
    if (!valid[f]) continue;
    for (int i = 0; i < n; ++i)
      EXPECT_NEAR(none.channels[static_cast<size_t>(f) * n + i], bvh.motion.frame(f)[i], 1e-9);
  }
}

// The gate's measure does not fall with the camera count: the mean reprojection errors
// measured on 20 train files at noise scale 1 on 4 and on 8 cameras (5.44 and 6.25 px) read
// alike, and 8 views are read as they are.
TEST(GateNoisePx, ReadsAFrameAsEightViewsWouldLeaveIt) {
  EXPECT_DOUBLE_EQ(GateNoisePx(6.25, 8), 6.25);
  EXPECT_NEAR(GateNoisePx(5.44, 4) / 6.25, 1.0, 0.02);
  EXPECT_GT(GateNoisePx(3.0, 2), GateNoisePx(3.0, 3));
  EXPECT_GT(GateNoisePx(3.0, 3), GateNoisePx(3.0, 4));
  EXPECT_LT(GateNoisePx(3.0, 16), 3.0);
  EXPECT_EQ(GateNoisePx(0.0, 4), 0.0);   // not measured
  EXPECT_EQ(GateNoisePx(-1.0, 4), -1.0);
  EXPECT_EQ(GateNoisePx(3.0, 1), 3.0);  // no residual to scale
}

// Filters of one model file share the network loaded by the first while any of them holds it
// (a new subject's filter reads no file in the pipeline's thread): with the file gone, another
// filter still builds; once none holds it, the next one reads the file again and names it.
TEST(PoseFilter, FiltersOfOneModelFileShareItWhileOneHoldsIt) {
  const Bvh bvh = Clip();
  const std::string path = test::TempDir("shared_model") + "/default.pt";
  std::filesystem::copy_file(std::string(MOCAP_SOURCE_DIR) + "/models/default.pt", path);
  FilterConfig config = ModelFilter(4);
  config.model = path;
  auto first = std::make_unique<PoseFilter>(config, bvh.skeleton, 30);
  std::filesystem::remove(path);
  EXPECT_EQ(PoseFilter(config, bvh.skeleton, 30).lookahead(), 4);
  first.reset();
  try {
    PoseFilter gone(config, bvh.skeleton, 30);
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("filter.model"), std::string::npos) << e.what();
  }
}

TEST(PoseFilter, BadSettingsNameTheField) {
  const Bvh bvh = Clip();
  FilterConfig config;
  config.kind = "model";
  config.model = test::DataPath("bvh/tiny.bvh");  // not a model
  try {
    PoseFilter filter(config, bvh.skeleton, 30);
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("field 'filter.model'"), std::string::npos) << e.what();
  }
  config.kind = "gaussian";
  config.sigma_frames = -1.0;
  EXPECT_THROW(PoseFilter(config, bvh.skeleton, 30), InputError);
  // A lookahead beyond the classical filter's window of history is not an error: the frames
  // waited for come on top of it (16 at 120 fps is the 4 of 30 fps).
  config.sigma_frames.reset();
  config.lookahead = 20;
  EXPECT_EQ(PoseFilter(config, bvh.skeleton, 120).lookahead(), 20);
}

}  // namespace
}  // namespace mocap
