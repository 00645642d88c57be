#include "denoise/filters.h"

#include <Eigen/Dense>
#include <cmath>

#include "ik/input_error.h"
#include "ik/rotation.h"

namespace mocap {
namespace {

constexpr double kPi = 3.14159265358979323846;

double EuroAlpha(double cutoff_hz, double fps) {
  return 1.0 / (1.0 + fps / (2.0 * kPi * cutoff_hz));
}

// Direct form II transposed state (s1, s2) of a section at rest on constant input x.
void SteadyState(const std::array<double, 5>& s, double x, double* state) {
  const double b1 = s[1], b2 = s[2], a1 = s[3], a2 = s[4];
  state[1] = (b2 - a2) * x;
  state[0] = (b1 - a1) * x + state[1];
}

double SectionStep(const std::array<double, 5>& s, double x, double* state) {
  const double y = s[0] * x + state[0];
  state[0] = s[1] * x - s[3] * y + state[1];
  state[1] = s[2] * x - s[4] * y;
  return y;
}

// Runs the cascade over `count` values starting at steady state for values[0].
void CascadeRun(const std::vector<std::array<double, 5>>& sos, double* values, int count,
                int step) {
  if (count <= 0) return;
  std::vector<double> state(2 * sos.size());
  for (size_t k = 0; k < sos.size(); ++k) SteadyState(sos[k], values[0], &state[2 * k]);
  for (int i = 0; i < count; ++i) {
    double v = values[static_cast<ptrdiff_t>(i) * step];
    for (size_t k = 0; k < sos.size(); ++k) v = SectionStep(sos[k], v, &state[2 * k]);
    values[static_cast<ptrdiff_t>(i) * step] = v;
  }
}

}  // namespace

std::string FilterName(FilterKind kind) {
  switch (kind) {
    case FilterKind::kNone:
      return "none";
    case FilterKind::kOneEuro:
      return "one_euro";
    case FilterKind::kButterworth:
      return "butterworth";
    case FilterKind::kSavgol:
      return "savgol";
    case FilterKind::kGaussian:
      return "gaussian";
  }
  return "?";
}

std::optional<FilterKind> ParseFilterKind(std::string_view name) {
  for (FilterKind k : {FilterKind::kNone, FilterKind::kOneEuro, FilterKind::kButterworth,
                       FilterKind::kSavgol, FilterKind::kGaussian}) {
    if (FilterName(k) == name) return k;
  }
  return std::nullopt;
}

void FilterParams::Check(double fps) const {
  auto fail = [](const std::string& m) { throw InputError("filter", m); };
  if (!(fps > 0)) fail("fps must be > 0");
  switch (kind) {
    case FilterKind::kNone:
      break;
    case FilterKind::kOneEuro:
      if (!(min_cutoff_hz > 0) || !(d_cutoff_hz > 0))
        fail("one_euro: min_cutoff_hz and d_cutoff_hz must be > 0");
      if (!(beta >= 0)) fail("one_euro: beta must be >= 0");
      break;
    case FilterKind::kButterworth:
      if (order < 1 || order > 8) fail("butterworth: order must lie in 1..8");
      if (!(cutoff_hz > 0 && cutoff_hz < fps / 2))
        fail("butterworth: cutoff_hz must lie in (0, fps/2)");
      break;
    case FilterKind::kSavgol:
      if (past < 0 || past > 1000) fail("savgol: past must lie in 0..1000");
      if (degree < 0 || degree > 6) fail("savgol: degree must lie in 0..6");
      break;
    case FilterKind::kGaussian:
      if (!(sigma_frames > 0 && sigma_frames < 100))
        fail("gaussian: sigma_frames must lie in (0, 100)");
      if (past < 0 || past > 1000) fail("gaussian: past must lie in 0..1000");
      break;
  }
}

std::string FilterParams::Describe() const {
  char buf[160];
  switch (kind) {
    case FilterKind::kNone:
      return "none";
    case FilterKind::kOneEuro:
      std::snprintf(buf, sizeof(buf), "one_euro min_cutoff_hz=%g beta=%g d_cutoff_hz=%g",
                    min_cutoff_hz, beta, d_cutoff_hz);
      return buf;
    case FilterKind::kButterworth:
      std::snprintf(buf, sizeof(buf), "butterworth order=%d cutoff_hz=%g", order, cutoff_hz);
      return buf;
    case FilterKind::kSavgol:
      std::snprintf(buf, sizeof(buf), "savgol past=%d degree=%d", past, degree);
      return buf;
    case FilterKind::kGaussian:
      std::snprintf(buf, sizeof(buf), "gaussian sigma_frames=%g past=%d", sigma_frames, past);
      return buf;
  }
  return "?";
}

std::vector<std::array<double, 5>> ButterworthSections(int order, double cutoff_hz, double fps) {
  std::vector<std::array<double, 5>> sos;
  const double w0 = 2.0 * kPi * cutoff_hz / fps;
  const double cos_w = std::cos(w0), sin_w = std::sin(w0);
  for (int k = 1; k <= order / 2; ++k) {
    // RBJ low-pass biquad; Butterworth poles give Q_k = 1 / (2 sin((2k - 1) pi / 2N)).
    const double q = 1.0 / (2.0 * std::sin((2 * k - 1) * kPi / (2.0 * order)));
    const double alpha = sin_w / (2.0 * q);
    const double a0 = 1.0 + alpha;
    const double b1 = (1.0 - cos_w) / a0;
    sos.push_back({b1 / 2.0, b1, b1 / 2.0, -2.0 * cos_w / a0, (1.0 - alpha) / a0});
  }
  if (order % 2) {
    const double K = std::tan(w0 / 2.0);
    sos.push_back({K / (1.0 + K), K / (1.0 + K), 0.0, (K - 1.0) / (K + 1.0), 0.0});
  }
  return sos;
}

std::complex<double> SectionsResponse(const std::vector<std::array<double, 5>>& sos, double freq_hz,
                                      double fps) {
  const std::complex<double> z1 = std::polar(1.0, -2.0 * kPi * freq_hz / fps);  // z^-1
  std::complex<double> h = 1.0;
  for (const auto& s : sos) {
    h *= (s[0] + s[1] * z1 + s[2] * z1 * z1) / (1.0 + s[3] * z1 + s[4] * z1 * z1);
  }
  return h;
}

std::vector<double> SavgolWeights(int past, int lookahead, int degree) {
  const int n = past + lookahead + 1;
  const int d = std::min(degree, n - 1);
  Eigen::MatrixXd A(n, d + 1);
  for (int i = 0; i < n; ++i) {
    const double k = i - past;
    double p = 1.0;
    for (int j = 0; j <= d; ++j, p *= k) A(i, j) = p;
  }
  // Row 0 of the pseudo-inverse: the fitted polynomial's value at offset 0.
  const Eigen::MatrixXd pinv = (A.transpose() * A).ldlt().solve(A.transpose());
  std::vector<double> weights(n);
  for (int i = 0; i < n; ++i) weights[i] = pinv(0, i);
  return weights;
}

void FiltFiltZeroPhase(int order, double cutoff_hz, double fps, double* values, int count,
                       int stride) {
  if (count < 2) return;
  const auto sos = ButterworthSections(order, cutoff_hz, fps);
  const int pad = std::min(count - 1, 3 * (order + 1));
  std::vector<double> x(count + 2 * pad);
  for (int i = 0; i < count; ++i) x[pad + i] = values[static_cast<ptrdiff_t>(i) * stride];
  for (int i = 1; i <= pad; ++i) {  // odd reflection about the end samples
    x[pad - i] = 2.0 * x[pad] - x[pad + i];
    x[pad + count - 1 + i] = 2.0 * x[pad + count - 1] - x[pad + count - 1 - i];
  }
  CascadeRun(sos, x.data(), static_cast<int>(x.size()), 1);
  CascadeRun(sos, x.data() + x.size() - 1, static_cast<int>(x.size()), -1);
  for (int i = 0; i < count; ++i) values[static_cast<ptrdiff_t>(i) * stride] = x[pad + i];
}

StreamFilter::StreamFilter(const FilterParams& params, int channels, int lookahead, double fps,
                           std::vector<bool> angle)
    : params_(params),
      channels_(channels),
      lookahead_(lookahead),
      fps_(fps),
      angle_(std::move(angle)) {
  params.Check(fps);
  MOCAP_CHECK(channels >= 0 && lookahead >= 0);
  if (angle_.empty()) angle_.assign(channels, false);
  MOCAP_CHECK(static_cast<int>(angle_.size()) == channels);
  switch (params.kind) {
    case FilterKind::kSavgol:
      past_ = params.past;
      if (params.degree == 0) {
        // A mean is a fit of degree 0: over more frames ahead than behind it leads the motion
        // (the mean of this frame and the next is half a frame early). It reads as many ahead
        // as behind, and the rest of the lookahead only delays.
        weights_ = SavgolWeights(past_, std::min(lookahead, past_), 0);
        weights_.resize(static_cast<size_t>(past_ + lookahead + 1), 0.0);
      } else {
        weights_ = SavgolWeights(past_, lookahead, params.degree);
      }
      break;
    case FilterKind::kGaussian: {
      past_ =
          params.past > 0 ? params.past : static_cast<int>(std::ceil(3.0 * params.sigma_frames));
      double sum = 0.0;
      for (int k = -past_; k <= lookahead; ++k) {
        weights_.push_back(std::exp(-0.5 * k * k / (params.sigma_frames * params.sigma_frames)));
        sum += weights_.back();
      }
      for (double& w : weights_) w /= sum;
      break;
    }
    case FilterKind::kButterworth:
      sos_ = ButterworthSections(params.order, params.cutoff_hz, fps);
      state_.assign(2 * sos_.size() * channels, 0.0);
      forward_ring_.assign(static_cast<size_t>(lookahead + 1) * channels, 0.0);
      break;
    case FilterKind::kOneEuro:
      euro_x_.assign(channels, 0.0);
      euro_dx_.assign(channels, 0.0);
      break;
    case FilterKind::kNone:
      break;
  }
  history_ = past_ + lookahead + 1;
  ring_.assign(static_cast<size_t>(history_) * channels, 0.0);
  previous_.assign(channels, 0.0);
  delayed_.assign(static_cast<size_t>(lookahead + 1) * channels, 0.0);
}

void StreamFilter::Reset() { count_ = 0; }

bool StreamFilter::Push(const double* in, double* out) {
  const int C = channels_;
  // Unwrap angles against the previous input.
  double* slot = &ring_[static_cast<size_t>(count_ % history_) * C];
  for (int c = 0; c < C; ++c) {
    slot[c] = (angle_[c] && count_ > 0) ? previous_[c] + WrapDeg(in[c] - previous_[c]) : in[c];
    previous_[c] = slot[c];
  }
  if (count_ == 0) {  // the first frame stands in for the whole past
    for (int h = 0; h < history_; ++h)
      std::copy(slot, slot + C, &ring_[static_cast<size_t>(h) * C]);
  }
  const int64_t t = count_++;
  switch (params_.kind) {
    case FilterKind::kNone:
    case FilterKind::kSavgol:
    case FilterKind::kGaussian: {
      if (t < lookahead_) return false;
      if (params_.kind == FilterKind::kNone) {
        std::copy_n(&ring_[static_cast<size_t>((t - lookahead_) % history_) * C], C, out);
        return true;
      }
      std::fill(out, out + C, 0.0);
      // Offsets -past..L around frame t - L: frames t - L - past .. t, oldest first. Slots of
      // frames before the stream's start still hold the copies of the first frame.
      for (int i = 0; i < history_; ++i) {
        const int64_t frame = t - lookahead_ - past_ + i;
        const double* x =
            &ring_[static_cast<size_t>(((frame % history_) + history_) % history_) * C];
        const double w = weights_[i];
        for (int c = 0; c < C; ++c) out[c] += w * x[c];
      }
      return true;
    }
    case FilterKind::kOneEuro: {
      double* delayed = &delayed_[static_cast<size_t>(t % (lookahead_ + 1)) * C];
      const double a_d = EuroAlpha(params_.d_cutoff_hz, fps_);
      for (int c = 0; c < C; ++c) {
        if (t == 0) {
          euro_x_[c] = slot[c];
          euro_dx_[c] = 0.0;
        } else {
          const double dx = (slot[c] - euro_x_[c]) * fps_;
          euro_dx_[c] += a_d * (dx - euro_dx_[c]);
          const double cutoff = params_.min_cutoff_hz + params_.beta * std::fabs(euro_dx_[c]);
          euro_x_[c] += EuroAlpha(cutoff, fps_) * (slot[c] - euro_x_[c]);
        }
        delayed[c] = euro_x_[c];
      }
      if (t < lookahead_) return false;
      std::copy_n(&delayed_[static_cast<size_t>((t - lookahead_) % (lookahead_ + 1)) * C], C, out);
      return true;
    }
    case FilterKind::kButterworth: {
      const int sections = static_cast<int>(sos_.size());
      const int depth = lookahead_ + 1;
      double* forward = &forward_ring_[static_cast<size_t>(t % depth) * C];
      for (int c = 0; c < C; ++c) {
        double* state = &state_[static_cast<size_t>(c) * 2 * sections];
        if (t == 0) {
          for (int k = 0; k < sections; ++k) SteadyState(sos_[k], slot[c], state + 2 * k);
          for (int h = 0; h < depth; ++h) forward_ring_[static_cast<size_t>(h) * C + c] = slot[c];
        }
        double v = slot[c];
        for (int k = 0; k < sections; ++k) v = SectionStep(sos_[k], v, state + 2 * k);
        forward[c] = v;
      }
      if (t < lookahead_) return false;
      // Backward over frames t, t-1, ..., t-L of the forward output, from steady state at t.
      double back_state[16];
      for (int c = 0; c < C; ++c) {
        const double start = forward[c];
        for (int k = 0; k < sections; ++k) SteadyState(sos_[k], start, back_state + 2 * k);
        double v = start;
        for (int i = 0; i <= lookahead_; ++i) {
          v = forward_ring_[static_cast<size_t>(((t - i) % depth + depth) % depth) * C + c];
          for (int k = 0; k < sections; ++k) v = SectionStep(sos_[k], v, back_state + 2 * k);
        }
        out[c] = v;
      }
      return true;
    }
  }
  return false;
}

}  // namespace mocap
