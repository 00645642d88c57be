#include "service/pose_filter.h"

#include <cmath>
#include <deque>

#include "ik/input_error.h"

namespace mocap {
namespace {

// Holds frames back by `lookahead` without changing them.
class DelayFilter : public PoseFilter {
 public:
  DelayFilter(int num_channels, int lookahead)
      : num_channels_(num_channels), lookahead_(lookahead) {}

  bool Push(const double* channels, bool valid, double* out, bool* out_valid) override {
    held_.push_back({std::vector<double>(channels, channels + num_channels_), valid});
    if (static_cast<int>(held_.size()) <= lookahead_) return false;
    return Flush(out, out_valid);
  }
  bool Flush(double* out, bool* out_valid) override {
    if (held_.empty()) return false;
    std::copy(held_.front().values.begin(), held_.front().values.end(), out);
    *out_valid = held_.front().valid;
    held_.pop_front();
    return true;
  }
  int lookahead() const override { return lookahead_; }
  void Reset() override {}
  std::string name() const override { return "none"; }

 private:
  struct Held {
    std::vector<double> values;
    bool valid;
  };
  int num_channels_, lookahead_;
  std::deque<Held> held_;
};

// One Euro filter (Casiez et al. 2012) per channel: a low-pass whose cutoff rises with speed,
// so slow motion is smoothed and fast motion keeps up. Causal: lookahead 0.
class OneEuroPoseFilter : public PoseFilter {
 public:
  OneEuroPoseFilter(int num_channels, double fps, const FilterConfig& c)
      : dt_s_(1.0 / fps),
        min_cutoff_(c.min_cutoff_hz),
        beta_(c.beta),
        d_cutoff_(c.d_cutoff_hz),
        x_(num_channels),
        dx_(num_channels) {}

  bool Push(const double* channels, bool valid, double* out, bool* out_valid) override {
    const size_t n = x_.size();
    if (!valid) {
      // Hold the last filtered pose; the history restarts with the next valid frame.
      for (size_t i = 0; i < n; ++i) out[i] = started_ ? x_[i] : channels[i];
      *out_valid = false;
      started_ = false;
      return true;
    }
    if (!started_) {
      for (size_t i = 0; i < n; ++i) {
        x_[i] = channels[i];
        dx_[i] = 0;
      }
      started_ = true;
    } else {
      const double a_d = Alpha(d_cutoff_);
      for (size_t i = 0; i < n; ++i) {
        const double dx = (channels[i] - x_[i]) / dt_s_;
        dx_[i] += a_d * (dx - dx_[i]);
        const double cutoff = min_cutoff_ + beta_ * std::abs(dx_[i]);
        x_[i] += Alpha(cutoff) * (channels[i] - x_[i]);
      }
    }
    std::copy(x_.begin(), x_.end(), out);
    *out_valid = true;
    return true;
  }
  bool Flush(double*, bool*) override { return false; }
  int lookahead() const override { return 0; }
  void Reset() override { started_ = false; }
  std::string name() const override { return "one_euro"; }

 private:
  double Alpha(double cutoff_hz) const {
    const double tau = 1.0 / (2.0 * M_PI * cutoff_hz);
    return 1.0 / (1.0 + tau / dt_s_);
  }

  double dt_s_, min_cutoff_, beta_, d_cutoff_;
  std::vector<double> x_, dx_;
  bool started_ = false;
};

}  // namespace

std::unique_ptr<PoseFilter> MakePoseFilter(const FilterConfig& config, const Skeleton& skeleton,
                                           double fps) {
  if (config.kind == "none")
    return std::make_unique<DelayFilter>(skeleton.num_channels(), config.lookahead);
  if (config.kind == "one_euro") {
    if (config.lookahead != 0)
      throw InputError("filter",
                       "field 'filter.lookahead': one_euro is causal; lookahead must be 0");
    return std::make_unique<OneEuroPoseFilter>(skeleton.num_channels(), fps, config);
  }
  throw InputError("filter",
                   "field 'filter.kind': '" + config.kind + "' is not available in this build");
}

}  // namespace mocap
