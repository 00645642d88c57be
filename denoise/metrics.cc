#include "denoise/metrics.h"

#include <cmath>

#include "ik/rotation.h"

namespace mocap {

MetricsAccumulator::MetricsAccumulator(const Skeleton& skeleton, const ChannelLayout& layout,
                                       double units_to_mm, bool angles_only)
    : skeleton_(&skeleton),
      layout_(&layout),
      units_to_mm_(units_to_mm),
      angles_only_(angles_only),
      joints_(skeleton.Joints()),
      per_angle_sq_(layout.num_angles(), 0.0) {}

void MetricsAccumulator::AddClip(const double* clean, const double* estimate,
                                 const uint8_t* spike_mask, int frames) {
  const ChannelLayout& layout = *layout_;
  const int C = layout.num_channels, na = layout.num_angles();
  std::vector<double> mixed(C);
  // Positions of the last three frames, clean and estimated (for the acceleration).
  std::vector<Vec3Vector> clean_pos(3), est_pos(3);
  WorldPose world;
  for (int t = 0; t < frames; ++t) {
    const double* c = clean + static_cast<size_t>(t) * C;
    const double* e = estimate + static_cast<size_t>(t) * C;
    for (int a = 0; a < na; ++a) {
      const double d = WrapDeg(e[layout.angle_channels[a]] - c[layout.angle_channels[a]]);
      angle_sq_ += d * d;
      per_angle_sq_[a] += d * d;
      if (spike_mask && spike_mask[static_cast<size_t>(t) * na + a]) {
        spike_sq_ += d * d;
        ++spike_angles_;
      }
    }
    angles_ += na;
    if (angles_only_) continue;
    for (int f = 0; f < layout.num_joints(); ++f) {
      Eigen::Vector3d ac, ae;
      for (int k = 0; k < 3; ++k) {
        ac[k] = c[layout.angle_channels[3 * f + k]];
        ae[k] = e[layout.angle_channels[3 * f + k]];
      }
      geodesic_ += GeodesicDistanceDeg(QuatFromEuler(ac, layout.orders[f]),
                                       QuatFromEuler(ae, layout.orders[f]));
      ++rotations_;
    }
    std::copy(c, c + C, mixed.begin());
    for (int a = 0; a < na; ++a) mixed[layout.angle_channels[a]] = e[layout.angle_channels[a]];
    const int slot = t % 3;
    ForwardKinematics(*skeleton_, c, &world);
    clean_pos[slot] = world.position;
    ForwardKinematics(*skeleton_, mixed.data(), &world);
    est_pos[slot] = world.position;
    for (int j : joints_)
      position_ += (clean_pos[slot][j] - est_pos[slot][j]).norm() * units_to_mm_;
    positions_ += joints_.size();
    if (t >= 2) {
      const int s1 = (t - 1) % 3, s0 = (t - 2) % 3;
      for (int j : joints_) {
        const Eigen::Vector3d a_clean =
            clean_pos[slot][j] - 2.0 * clean_pos[s1][j] + clean_pos[s0][j];
        const Eigen::Vector3d a_est = est_pos[slot][j] - 2.0 * est_pos[s1][j] + est_pos[s0][j];
        accel_ += (a_clean - a_est).norm() * units_to_mm_;
      }
      accels_ += joints_.size();
    }
  }
  frames_ += frames;
}

void MetricsAccumulator::Merge(const MetricsAccumulator& o) {
  angle_sq_ += o.angle_sq_;
  for (size_t a = 0; a < per_angle_sq_.size(); ++a) per_angle_sq_[a] += o.per_angle_sq_[a];
  spike_sq_ += o.spike_sq_;
  geodesic_ += o.geodesic_;
  position_ += o.position_;
  accel_ += o.accel_;
  angles_ += o.angles_;
  spike_angles_ += o.spike_angles_;
  rotations_ += o.rotations_;
  positions_ += o.positions_;
  accels_ += o.accels_;
  frames_ += o.frames_;
}

DenoiseMetrics MetricsAccumulator::Result() const {
  DenoiseMetrics m;
  auto ratio = [](double sum, int64_t n) { return n ? sum / n : 0.0; };
  m.angle_rmse_deg = std::sqrt(ratio(angle_sq_, angles_));
  m.spike_angle_rmse_deg = std::sqrt(ratio(spike_sq_, spike_angles_));
  m.geodesic_deg = ratio(geodesic_, rotations_);
  m.mpjpe_mm = ratio(position_, positions_);
  m.accel_mm = ratio(accel_, accels_);
  m.frames = frames_;
  for (double sq : per_angle_sq_)
    m.angle_rmse_per_angle_deg.push_back(std::sqrt(ratio(sq, frames_)));
  m.spike_angles = spike_angles_;
  return m;
}

}  // namespace mocap
