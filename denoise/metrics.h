// Error metrics of a denoised motion against the clean one.
#pragma once

#include <cstdint>
#include <vector>

#include "denoise/channel_layout.h"
#include "ik/fk.h"
#include "ik/skeleton.h"

namespace mocap {

struct DenoiseMetrics {
  double angle_rmse_deg = 0.0;  // feature angles, wrapped per-angle difference
  double geodesic_deg = 0.0;    // mean rotation angle between clean and estimated local rotations
  double mpjpe_mm = 0.0;        // mean joint position error, FK with the clean root
  double accel_mm =
      0.0;  // mean |clean - estimated| second difference of joint positions, mm/frame^2
  double spike_angle_rmse_deg =
      0.0;  // angle RMSE over the angles inside spikes only (0 without spikes)
  int64_t frames = 0;
  int64_t spike_angles = 0;
  std::vector<double> angle_rmse_per_angle_deg;  // per feature angle (layout order)
};

// Accumulates metrics over clips. Joints measured: every joint that is not an End Site.
class MetricsAccumulator {
 public:
  // units_to_mm converts the skeleton's length unit (10 for centimetres). With angles_only,
  // only the angle RMSEs are computed (no forward kinematics: fast, for tuning).
  MetricsAccumulator(const Skeleton& skeleton, const ChannelLayout& layout, double units_to_mm,
                     bool angles_only = false);

  // clean, estimate: frames x num_channels frames. Only the estimate's feature angles count:
  // its root channels are taken from the clean motion. spike_mask (frames x num_angles) may
  // be null.
  void AddClip(const double* clean, const double* estimate, const uint8_t* spike_mask, int frames);
  void Merge(const MetricsAccumulator& other);
  DenoiseMetrics Result() const;

 private:
  const Skeleton* skeleton_;
  const ChannelLayout* layout_;
  double units_to_mm_;
  bool angles_only_;
  std::vector<int> joints_;
  std::vector<double> per_angle_sq_;
  double angle_sq_ = 0.0, spike_sq_ = 0.0, geodesic_ = 0.0, position_ = 0.0, accel_ = 0.0;
  int64_t angles_ = 0, spike_angles_ = 0, rotations_ = 0, positions_ = 0, accels_ = 0, frames_ = 0;
};

}  // namespace mocap
