// Classical temporal filters, the baselines of the denoiser (and the root-translation filter
// of the streaming denoiser), all streaming with a lookahead of L frames: frame t's output is
// produced when frame t + L has arrived.
//  - One Euro (Casiez et al. 2012): adaptive first-order low-pass, causal (uses no lookahead;
//    its output is simply delayed).
//  - Butterworth low-pass (order N, cutoff in Hz), as second-order sections: causal forward
//    pass; with L > 0 a backward pass over the L newest forward outputs, started at steady
//    state, approximates zero-phase filtering. FiltFiltZeroPhase filters a whole sequence
//    forward and backward (offline).
//  - Savitzky-Golay: least-squares polynomial of degree d over frames [t - past, t + L],
//    evaluated at t (past = L is the classic centred window W = 2L + 1). Degree 0 (a mean)
//    reads at most `past` frames ahead: beyond, it would lead the motion.
//  - Gaussian: weights exp(-k^2 / 2 sigma^2) over k in [-past, L], normalised.
// A stream starts by repeating its first frame into the past, so there is no start-up transient.
#pragma once

#include <array>
#include <complex>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace mocap {

enum class FilterKind { kNone, kOneEuro, kButterworth, kSavgol, kGaussian };
std::string FilterName(FilterKind kind);  // "none", "one_euro", "butterworth", "savgol", "gaussian"
std::optional<FilterKind> ParseFilterKind(std::string_view name);

struct FilterParams {
  FilterKind kind = FilterKind::kOneEuro;
  // One Euro
  double min_cutoff_hz = 1.0;
  double beta = 0.0;         // cutoff grows by beta per (unit / s) of speed
  double d_cutoff_hz = 1.0;  // low-pass of the speed estimate
  // Butterworth
  int order = 2;
  double cutoff_hz = 4.0;
  // Savitzky-Golay and Gaussian: frames before the output frame (Gaussian: 0 means ceil(3 sigma))
  int past = 4;
  int degree = 2;
  double sigma_frames = 2.0;

  // Throws InputError("filter", ...) naming the bad field.
  void Check(double fps) const;
  // "one_euro min_cutoff_hz=1 beta=0.01 d_cutoff_hz=1", ...
  std::string Describe() const;
};

// A bank of `channels` independent streaming filters with lookahead L.
class StreamFilter {
 public:
  StreamFilter() = default;
  // angle[c] says channel c is an angle in degrees: it is unwrapped along time before
  // filtering, so a wrap at +-180 is not a step (outputs are then continuous, unwrapped).
  StreamFilter(const FilterParams& params, int channels, int lookahead, double fps,
               std::vector<bool> angle = {});

  int channels() const { return channels_; }
  int lookahead() const { return lookahead_; }
  void Reset();
  // Pushes frame t; returns true and writes the output for frame t - L once it exists.
  bool Push(const double* in, double* out);

 private:
  void FilterNewest(double* out);

  FilterParams params_;
  int channels_ = 0, lookahead_ = 0;
  double fps_ = 30.0;
  std::vector<bool> angle_;
  int64_t count_ = 0;
  // Ring of raw (unwrapped) inputs, history_ frames deep.
  int history_ = 1;
  std::vector<double> ring_;
  std::vector<double> previous_;  // last raw input (for unwrapping)
  // FIR weights over offsets -past..L (Savitzky-Golay, Gaussian).
  std::vector<double> weights_;
  int past_ = 0;
  // One Euro state.
  std::vector<double> euro_x_, euro_dx_;
  // Butterworth: second-order sections (b0 b1 b2 a1 a2), forward states, forward-output ring.
  std::vector<std::array<double, 5>> sos_;
  std::vector<double> state_;
  std::vector<double> forward_ring_;
  // Ring of outputs computed at the newest frame that belong L frames back (One Euro).
  std::vector<double> delayed_;
};

// Butterworth low-pass second-order sections for `order` (a first-order section when odd,
// stored with b2 = a2 = 0) and cutoff/fps.
std::vector<std::array<double, 5>> ButterworthSections(int order, double cutoff_hz, double fps);
// Frequency response of a cascade of sections at freq_hz.
std::complex<double> SectionsResponse(const std::vector<std::array<double, 5>>& sos, double freq_hz,
                                      double fps);
// Savitzky-Golay weights for offsets -past..lookahead (polynomial of `degree`, value at 0).
std::vector<double> SavgolWeights(int past, int lookahead, int degree);

// Forward-backward Butterworth over a whole sequence (values[t * stride], t < count), in
// place, edges padded by reflection: zero phase, magnitude response squared.
void FiltFiltZeroPhase(int order, double cutoff_hz, double fps, double* values, int count,
                       int stride = 1);

}  // namespace mocap
