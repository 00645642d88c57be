#include "denoise/filters.h"

#include <gtest/gtest.h>

#include <cmath>

#include "ik/input_error.h"
#include "ik/rotation.h"

namespace mocap {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kFps = 30.0;

FilterParams Params(FilterKind kind) {
  FilterParams p;
  p.kind = kind;
  return p;
}

// Streams `x` through a one-channel filter; returns the outputs aligned with the inputs.
std::vector<double> Stream(const FilterParams& p, int lookahead, const std::vector<double>& x,
                           bool angle = false) {
  StreamFilter f(p, 1, lookahead, kFps, {angle});
  std::vector<double> y;
  double out;
  for (double v : x) {
    if (f.Push(&v, &out)) y.push_back(out);
  }
  // Pad the end with the last input so every frame gets an output.
  for (int i = 0; i < lookahead; ++i) {
    f.Push(&x.back(), &out);
    y.push_back(out);
  }
  return y;
}

// Steady-state amplitude of the filter's response to a sine of freq_hz (after start-up).
double Gain(const FilterParams& p, int lookahead, double freq_hz) {
  std::vector<double> x(600);
  for (size_t t = 0; t < x.size(); ++t) x[t] = std::sin(2 * kPi * freq_hz * t / kFps);
  const std::vector<double> y = Stream(p, lookahead, x);
  double peak = 0;
  for (size_t t = 300; t < 580; ++t) peak = std::max(peak, std::fabs(y[t]));
  return peak;
}

TEST(Butterworth, FrequencyResponseIsMaximallyFlatWithMinus3dBAtTheCutoff) {
  for (int order : {1, 2, 4}) {
    const auto sos = ButterworthSections(order, 5.0, kFps);
    EXPECT_NEAR(std::abs(SectionsResponse(sos, 0.0, kFps)), 1.0, 1e-12) << order;
    EXPECT_NEAR(std::abs(SectionsResponse(sos, 5.0, kFps)), 1.0 / std::sqrt(2.0), 1e-9) << order;
    double previous = 1.0;
    for (double f = 0.5; f < 15.0; f += 0.5) {  // monotonic, no ripple
      const double g = std::abs(SectionsResponse(sos, f, kFps));
      EXPECT_LE(g, previous + 1e-12);
      previous = g;
    }
    // Steeper with the order: at 10 Hz, well below the first-order roll-off.
    if (order == 4) {
      EXPECT_LT(std::abs(SectionsResponse(sos, 10.0, kFps)), 0.1);
    }
  }
  // The streamed filter realises that response: a 5 Hz sine comes out at 1/sqrt(2).
  FilterParams p = Params(FilterKind::kButterworth);
  p.order = 2;
  p.cutoff_hz = 5.0;
  EXPECT_NEAR(Gain(p, 0, 5.0), 1.0 / std::sqrt(2.0), 0.01);
  EXPECT_NEAR(Gain(p, 0, 1.0), 1.0, 0.01);
  EXPECT_LT(Gain(p, 0, 12.0), 0.2);
}

TEST(Butterworth, ZeroPhaseSquaresTheMagnitudeWithoutDelay) {
  const double f = 3.0;
  std::vector<double> x(300);
  for (size_t t = 0; t < x.size(); ++t) x[t] = std::sin(2 * kPi * f * t / kFps);
  std::vector<double> y = x;
  FiltFiltZeroPhase(2, 5.0, kFps, y.data(), static_cast<int>(y.size()));
  const double g = std::norm(SectionsResponse(ButterworthSections(2, 5.0, kFps), f, kFps));
  for (size_t t = 100; t < 200; ++t) EXPECT_NEAR(y[t], g * x[t], 0.01);  // same phase
}

TEST(Butterworth, LookaheadReducesTheLag) {
  FilterParams p = Params(FilterKind::kButterworth);
  p.cutoff_hz = 2.0;
  std::vector<double> ramp(120);
  for (size_t t = 0; t < ramp.size(); ++t) ramp[t] = t < 30 ? 0.0 : (t - 30.0);
  const std::vector<double> causal = Stream(p, 0, ramp), ahead = Stream(p, 8, ramp);
  // On the ramp a causal low-pass lags behind; the backward pass over 8 frames pulls it back.
  EXPECT_GT(ramp[90] - causal[90], 2.0);
  EXPECT_LT(std::fabs(ramp[90] - ahead[90]), 0.5 * (ramp[90] - causal[90]));
}

TEST(Savgol, PreservesPolynomialsUpToItsDegree) {
  for (int degree : {0, 1, 2, 3}) {
    for (int lookahead : {0, 2, 8}) {
      FilterParams p = Params(FilterKind::kSavgol);
      p.degree = degree;
      p.past = 6;
      std::vector<double> x(80);
      for (size_t t = 0; t < x.size(); ++t) {
        const double u = t / 10.0;
        x[t] = 1.0 + (degree >= 1 ? 2 * u : 0) + (degree >= 2 ? -0.5 * u * u : 0) +
               (degree >= 3 ? 0.1 * u * u * u : 0);
      }
      const std::vector<double> y = Stream(p, lookahead, x);
      // Away from the edges (where the stream repeats its first/last frame), exact.
      for (size_t t = 10; t + 10 < x.size(); ++t)
        ASSERT_NEAR(y[t], x[t], 1e-8) << degree << " " << lookahead << " " << t;
    }
  }
  // The weights of a centred window sum to one and are symmetric.
  const std::vector<double> w = SavgolWeights(3, 3, 2);
  double sum = 0;
  for (double v : w) sum += v;
  EXPECT_NEAR(sum, 1.0, 1e-12);
  EXPECT_NEAR(w[0], w[6], 1e-12);
  EXPECT_NEAR(w[3], 7.0 / 21.0, 1e-12);  // the classic 7-point quadratic: (-2 3 6 7 6 3 -2) / 21
}

// A mean (degree 0) over more frames ahead than behind would lead a ramp (the mean of a frame
// and the next is half a frame early): it reads as many frames ahead as behind, and a longer
// lookahead only delays it (a lookahead shorter than `past` still lags, as tuned). A tuned "past 0, degree 0" (no smoothing, at lookahead 0) stays
// no smoothing at lookahead 1.
TEST(Savgol, AMeanReadsNoMoreFramesAheadThanBehind) {
  std::vector<double> ramp(60);
  for (size_t t = 0; t < ramp.size(); ++t) ramp[t] = 0.5 * t;
  for (int past : {0, 1, 3}) {
    for (int lookahead : {past, past + 1, past + 4}) {
      FilterParams p = Params(FilterKind::kSavgol);
      p.degree = 0;
      p.past = past;
      const std::vector<double> y = Stream(p, lookahead, ramp);
      for (size_t t = 10; t + 10 < ramp.size(); ++t)
        ASSERT_NEAR(y[t], ramp[t], 1e-9) << "past " << past << ", lookahead " << lookahead;
    }
  }
  std::vector<double> wave(60);
  for (size_t t = 0; t < wave.size(); ++t) wave[t] = std::sin(0.7 * t) + 0.1 * t;
  FilterParams none = Params(FilterKind::kSavgol);
  none.degree = 0;
  none.past = 0;
  const std::vector<double> y = Stream(none, 1, wave);
  for (size_t t = 0; t + 1 < wave.size(); ++t) ASSERT_NEAR(y[t], wave[t], 1e-12) << t;
  // Degree 1 uses the whole lookahead: its weights reach frame t + L.
  EXPECT_NE(SavgolWeights(0, 2, 1).back(), 0.0);
}

TEST(OneEuro, WithoutBetaIsAFirstOrderLowPassAtTheMinimumCutoff) {
  FilterParams p = Params(FilterKind::kOneEuro);
  p.min_cutoff_hz = 1.0;
  p.beta = 0.0;
  std::vector<double> step(60, 1.0);
  step[0] = 0.0;
  const std::vector<double> y = Stream(p, 0, step);
  const double alpha = 1.0 / (1.0 + kFps / (2 * kPi * 1.0));
  for (int n = 1; n < 60; ++n) EXPECT_NEAR(y[n], 1.0 - std::pow(1.0 - alpha, n), 1e-12);
  // Its -3 dB point is the cutoff (first-order, for cutoff << fps).
  EXPECT_NEAR(Gain(p, 0, 1.0), 1.0 / std::sqrt(2.0), 0.05);
}

TEST(OneEuro, BetaRaisesTheCutoffWithSpeed) {
  FilterParams slow = Params(FilterKind::kOneEuro), fast = slow;
  slow.min_cutoff_hz = fast.min_cutoff_hz = 0.5;
  fast.beta = 0.05;
  std::vector<double> ramp(90);
  for (size_t t = 0; t < ramp.size(); ++t) ramp[t] = 3.0 * t;  // 90 units/s
  const double lag_slow = ramp[80] - Stream(slow, 0, ramp)[80];
  const double lag_fast = ramp[80] - Stream(fast, 0, ramp)[80];
  EXPECT_GT(lag_slow, 20.0);
  EXPECT_LT(lag_fast, 0.25 * lag_slow);
  // A still signal is left alone either way.
  const std::vector<double> still(30, 4.0);
  for (double v : Stream(fast, 0, still)) EXPECT_DOUBLE_EQ(v, 4.0);
}

TEST(Gaussian, AveragesWithUnitGainAndUsesTheLookahead) {
  FilterParams p = Params(FilterKind::kGaussian);
  p.sigma_frames = 2.0;
  p.past = 0;  // ceil(3 sigma)
  const std::vector<double> constant(40, -3.0);
  for (double v : Stream(p, 4, constant)) EXPECT_NEAR(v, -3.0, 1e-12);
  // Centred (past = L = 6 = 3 sigma): a line passes unchanged; causal: it lags.
  std::vector<double> line(80);
  for (size_t t = 0; t < line.size(); ++t) line[t] = 0.5 * t;
  EXPECT_NEAR(Stream(p, 6, line)[40], line[40], 1e-9);
  EXPECT_LT(Stream(p, 0, line)[40], line[40] - 0.5);
}

TEST(StreamFilter, OutputsFrameTMinusLookaheadAndUnwrapsAngles) {
  FilterParams p = Params(FilterKind::kNone);
  StreamFilter f(p, 1, 3, kFps, {true});
  double out = 0;
  const double x[6] = {170, 178, -175, -170, -165, 179};
  std::vector<double> y;
  for (double v : x) {
    if (f.Push(&v, &out)) y.push_back(out);
  }
  ASSERT_EQ(y.size(), 3u);  // frames 0..2 once frames 3..5 arrived
  EXPECT_DOUBLE_EQ(y[0], 170);
  EXPECT_DOUBLE_EQ(y[2], 185);  // -175 unwrapped after 178
  // A smoothing filter across the wrap does not see a 350-degree step.
  FilterParams g = Params(FilterKind::kGaussian);
  g.sigma_frames = 1.5;
  g.past = 0;
  std::vector<double> wrap(40);
  for (size_t t = 0; t < wrap.size(); ++t) wrap[t] = WrapDeg(160.0 + 2.0 * t);
  const std::vector<double> smooth = Stream(g, 5, wrap, true);  // past = L = 5: symmetric
  for (size_t t = 5; t + 5 < wrap.size(); ++t) EXPECT_NEAR(WrapDeg(smooth[t] - wrap[t]), 0.0, 1e-6);
  f.Reset();
  EXPECT_FALSE(f.Push(&x[0], &out));
}

TEST(FilterParams, ChecksNameTheField) {
  FilterParams p = Params(FilterKind::kButterworth);
  p.cutoff_hz = 20.0;  // above Nyquist at 30 fps
  try {
    p.Check(kFps);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("cutoff_hz"), std::string::npos);
  }
  EXPECT_EQ(ParseFilterKind("savgol"), FilterKind::kSavgol);
  EXPECT_FALSE(ParseFilterKind("kalman"));
}

}  // namespace
}  // namespace mocap
