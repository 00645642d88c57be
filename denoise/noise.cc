#include "denoise/noise.h"

#include <algorithm>
#include <cmath>

#include "ik/input_error.h"

namespace mocap {
namespace {

constexpr double kRadPerDeg = 3.14159265358979323846 / 180.0;
// |cos(middle angle)| below this (middle angle beyond 60 degrees) counts as near gimbal lock.
constexpr double kLockCos = 0.5;

}  // namespace

std::string RandomNoiseName(RandomNoiseKind kind) {
  switch (kind) {
    case RandomNoiseKind::kNone:
      return "none";
    case RandomNoiseKind::kNaive:
      return "naive";
    case RandomNoiseKind::kCorrected:
      return "corrected";
  }
  return "?";
}

std::optional<RandomNoiseKind> ParseRandomNoise(std::string_view name) {
  for (RandomNoiseKind k :
       {RandomNoiseKind::kNone, RandomNoiseKind::kNaive, RandomNoiseKind::kCorrected}) {
    if (RandomNoiseName(k) == name) return k;
  }
  return std::nullopt;
}

std::optional<NoiseConfig> NoiseConfig::FromPreset(std::string_view name) {
  NoiseConfig config;
  if (name == "paper") return config;
  if (name == "random") {
    config.spikes = false;
    return config;
  }
  if (name == "spikes") {
    config.random = RandomNoiseKind::kNone;
    return config;
  }
  if (name == "none") {
    config.random = RandomNoiseKind::kNone;
    config.spikes = false;
    return config;
  }
  return std::nullopt;
}

void NoiseConfig::Check() const {
  if (!(sigma_max_deg >= 0.0 && sigma_max_deg <= 90.0))
    throw InputError("noise",
                     "sigma_max_deg must lie in [0, 90], got " + std::to_string(sigma_max_deg));
  if (max_spikes < 0) throw InputError("noise", "max_spikes must be >= 0");
  if (!(spike_length_std_frames >= 0.0))
    throw InputError("noise", "spike_length_std_frames must be >= 0");
  if (min_spike_frames < 1) throw InputError("noise", "min_spike_frames must be >= 1");
  if (block_frames < 1) throw InputError("noise", "block_frames must be >= 1");
}

void AddRandomNoise(const ChannelLayout& layout, RandomNoiseKind kind, double sigma_deg,
                    double* angles, int frames, Rng& rng) {
  const int na = layout.num_angles();
  const int nj = layout.num_joints();
  if (kind == RandomNoiseKind::kNone || sigma_deg <= 0.0) return;
  if (kind == RandomNoiseKind::kNaive) {
    for (int i = 0; i < frames * na; ++i)
      angles[i] = WrapDeg(angles[i] + rng.Normal(0.0, sigma_deg));
    return;
  }
  const double own_sigma = sigma_deg / std::sqrt(2.0);
  // World orientations relative to the feature root's parent (the same in both poses).
  thread_local std::vector<Eigen::Matrix3d> clean_world, noisy_world;
  clean_world.resize(nj);
  noisy_world.resize(nj);
  for (int t = 0; t < frames; ++t) {
    double* frame = angles + static_cast<size_t>(t) * na;
    for (int f = 0; f < nj; ++f) {
      const Eigen::Vector3d c(frame[3 * f], frame[3 * f + 1], frame[3 * f + 2]);
      const int p = layout.parent[f];
      const Eigen::Matrix3d clean_parent = p >= 0 ? clean_world[p] : Eigen::Matrix3d::Identity();
      const Eigen::Matrix3d noisy_parent = p >= 0 ? noisy_world[p] : Eigen::Matrix3d::Identity();
      clean_world[f] = clean_parent * MatrixFromEuler(c, layout.orders[f]);
      Eigen::Vector3d noisy;
      if (std::fabs(std::cos(c[1] * kRadPerDeg)) >= kLockCos) {
        Eigen::Vector3d n;
        for (int k = 0; k < 3; ++k) n[k] = rng.Normal(0.0, own_sigma);
        // The joint's error relative to its clean parent is its own draw alone.
        noisy_world[f] = clean_parent * MatrixFromEuler(c + n, layout.orders[f]);
        noisy =
            EulerFromMatrixNear(noisy_parent.transpose() * noisy_world[f], layout.orders[f], c + n);
      } else {
        // Near gimbal lock any change of orientation is magnified in the first and last
        // angles, so this joint takes plain per-angle noise and its children compensate.
        for (int k = 0; k < 3; ++k) noisy[k] = c[k] + rng.Normal(0.0, sigma_deg);
        noisy_world[f] = noisy_parent * MatrixFromEuler(noisy, layout.orders[f]);
      }
      for (int k = 0; k < 3; ++k) frame[3 * f + k] = WrapDeg(noisy[k]);
    }
  }
}

int AddSpikes(const ChannelLayout& layout, const NoiseConfig& config, Span<const AngleClip> donors,
              int exclude, double* angles, int frames, int block_begin, int block_end,
              uint8_t* spike_mask, Rng& rng) {
  if (!config.spikes || config.max_spikes == 0 || donors.empty() || block_begin >= block_end)
    return 0;
  const int na = layout.num_angles();
  const int first_joint = config.spike_top_joint || layout.num_joints() == 1 ? 0 : 1;
  const int count = rng.UniformInt(config.max_spikes + 1);
  for (int s = 0; s < count; ++s) {
    const int start = block_begin + rng.UniformInt(block_end - block_begin);
    const int length = std::max(
        config.min_spike_frames,
        static_cast<int>(std::lround(std::fabs(rng.Normal(0.0, config.spike_length_std_frames)))));
    const int joint = first_joint + rng.UniformInt(layout.num_joints() - first_joint);
    int donor = rng.UniformInt(static_cast<int>(donors.size()));
    if (donor == exclude && donors.size() > 1) {
      donor = (donor + 1 + rng.UniformInt(static_cast<int>(donors.size()) - 1)) %
              static_cast<int>(donors.size());
    }
    const AngleClip& clip = donors[donor];
    const int donor_start = clip.frames > length ? rng.UniformInt(clip.frames - length + 1) : 0;
    const int a0 = 3 * joint, a1 = 3 * layout.subtree_end[joint];
    const int end = std::min(frames, start + length);
    for (int t = start; t < end; ++t) {
      const int dt = std::min(clip.frames - 1, donor_start + (t - start));
      const double* from = clip.angles + static_cast<size_t>(dt) * na;
      double* to = angles + static_cast<size_t>(t) * na;
      for (int a = a0; a < a1; ++a) to[a] = from[a];
      if (spike_mask)
        std::fill(spike_mask + static_cast<size_t>(t) * na + a0,
                  spike_mask + static_cast<size_t>(t) * na + a1, 1);
    }
  }
  return count;
}

NoiseRecord CorruptAngles(const ChannelLayout& layout, const NoiseConfig& config,
                          Span<const AngleClip> donors, int exclude, double* angles, int frames,
                          int noise_begin, uint8_t* spike_mask, Rng& rng) {
  NoiseRecord record;
  if (config.random != RandomNoiseKind::kNone)
    record.sigma_deg = rng.Uniform(0.0, config.sigma_max_deg);
  if (config.spikes) {
    for (int b = 0; b < frames; b += config.block_frames) {
      record.spikes += AddSpikes(layout, config, donors, exclude, angles, frames, b,
                                 std::min(frames, b + config.block_frames), spike_mask, rng);
    }
  }
  const int na = layout.num_angles();
  AddRandomNoise(layout, config.random, record.sigma_deg,
                 angles + static_cast<size_t>(noise_begin) * na, frames - noise_begin, rng);
  return record;
}

}  // namespace mocap
