#include "service/pose_filter.h"

#include <cmath>

#include "ik/input_error.h"

namespace mocap {

PoseFilter::PoseFilter(const FilterConfig& c, const Skeleton& skeleton, double fps)
    : name_(c.kind),
      num_channels_(skeleton.num_channels()),
      lookahead_(c.lookahead),
      dt_s_(1.0 / fps),
      min_cutoff_hz_(c.min_cutoff_hz.value_or(1.5)),
      beta_(c.beta.value_or(0.3)),
      d_cutoff_hz_(c.d_cutoff_hz.value_or(1.0)),
      one_euro_(c.kind == "one_euro"),
      x_(num_channels_),
      dx_(num_channels_),
      last_valid_(num_channels_) {
  if (c.kind != "one_euro" && c.kind != "none")
    throw InputError("filter",
                     "field 'filter.kind': '" + c.kind + "' is not available in this build");
  if (!(fps > 0)) throw InputError("filter", "the frame rate must be positive");
}

PoseFilter::~PoseFilter() = default;

void PoseFilter::Smooth(const double* in, bool valid, double* out) {
  // Lost frames hold the last valid pose.
  if (valid) {
    std::copy(in, in + num_channels_, last_valid_.begin());
    have_valid_ = true;
  }
  const double* source = valid || !have_valid_ ? in : last_valid_.data();
  if (!one_euro_ || !valid) {
    std::copy(source, source + num_channels_, out);
    if (!valid) started_ = false;  // the One Euro history restarts with the next valid frame
    return;
  }
  // One Euro (Casiez et al. 2012): a low-pass whose cutoff rises with speed.
  auto alpha = [&](double cutoff_hz) {
    const double tau = 1.0 / (2.0 * M_PI * cutoff_hz);
    return 1.0 / (1.0 + tau / dt_s_);
  };
  if (!started_) {
    std::copy(in, in + num_channels_, x_.begin());
    std::fill(dx_.begin(), dx_.end(), 0.0);
    started_ = true;
  } else {
    const double a_d = alpha(d_cutoff_hz_);
    for (int i = 0; i < num_channels_; ++i) {
      const double dx = (in[i] - x_[i]) / dt_s_;
      dx_[i] += a_d * (dx - dx_[i]);
      x_[i] += alpha(min_cutoff_hz_ + beta_ * std::abs(dx_[i])) * (in[i] - x_[i]);
    }
  }
  std::copy(x_.begin(), x_.end(), out);
}

bool PoseFilter::Push(const double* channels, bool valid, bool reset, double* out, bool* out_valid,
                      int64_t* out_index) {
  if (reset) {
    // Frames still waiting belong to the old segment: they are dropped, and the history goes.
    while (!held_.empty()) {
      spare_.push_back(std::move(held_.front()));
      held_.pop_front();
    }
    started_ = false;
    have_valid_ = false;
  }
  Held item;
  if (!spare_.empty()) {
    item = std::move(spare_.back());
    spare_.pop_back();
  }
  item.values.resize(num_channels_);
  Smooth(channels, valid, item.values.data());
  item.valid = valid;
  item.index = next_index_++;
  held_.push_back(std::move(item));
  if (static_cast<int>(held_.size()) <= lookahead_) return false;
  return Flush(out, out_valid, out_index);
}

bool PoseFilter::Flush(double* out, bool* out_valid, int64_t* out_index) {
  if (held_.empty()) return false;
  Held& front = held_.front();
  std::copy(front.values.begin(), front.values.end(), out);
  *out_valid = front.valid;
  *out_index = front.index;
  spare_.push_back(std::move(front));
  held_.pop_front();
  return true;
}

}  // namespace mocap
