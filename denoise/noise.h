// Synthetic noise for training and evaluation (paper §4.1): random Gaussian noise on the joint
// angles and spike noise, where a joint's subtree briefly takes another motion's rotations.
//
// Random noise, per sample (or per file) sigma ~ U(0, sigma_max):
//  - naive: every angle of every frame gets independent N(0, sigma^2).
//  - corrected (the paper's idea, our formulation): each feature joint j draws
//    n_j ~ N(0, sigma^2 / 2) per angle and its world orientation becomes
//        W'_j = W_parent(clean) * E_j(c_j + n_j),
//    i.e. the joint's own error is measured against the CLEAN parent: the parent's error is
//    compensated in the child. In local channels, R'_j = W'_parent^-1 * W'_j, written back as
//    the Euler angles nearest c_j + n_j. Consequences (tested):
//      * a joint's orientation error relative to its clean parent is its own draw, at every
//        depth, so the 3D error each bone adds (per unit length) does not grow from root to
//        leaves; with naive noise it grows, because every bone inherits all of its ancestors'
//        rotation errors;
//      * the local angles move by n_j plus the compensation of the parent's draw, as large
//        again, so a local angle has standard deviation ~sigma (sqrt(2) * sigma/sqrt(2)).
//    Joints near gimbal lock in the clean frame (|cos(middle angle)| < 0.5, e.g. the shared
//    skeleton's Spine at 84-90 degrees) would see any change of orientation magnified in
//    their first and last angles; they take plain N(0, sigma^2) per-angle noise instead (their
//    per-angle standard deviation is sigma too) and their children compensate.
// Spike noise: in every block of `block_frames` frames, k ~ U{0..max_spikes} spikes start at
// uniform positions; each picks a random feature joint and for max(min_frames, |N(0, s^2)|)
// frames (s = spike_length_std_frames, may run past the block) copies that joint's subtree
// angles from another motion at a random time. Spikes come first, random noise on top.
// Noisy angles are wrapped into (-180, 180], as an IK solver would report them.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "denoise/channel_layout.h"
#include "denoise/random.h"
#include "ik/span.h"

namespace mocap {

enum class RandomNoiseKind { kNone, kNaive, kCorrected };
std::string RandomNoiseName(RandomNoiseKind kind);
std::optional<RandomNoiseKind> ParseRandomNoise(std::string_view name);

struct NoiseConfig {
  RandomNoiseKind random = RandomNoiseKind::kCorrected;
  double sigma_max_deg = 10.0;
  bool spikes = true;
  int max_spikes = 3;  // per block, drawn uniformly from 0..max_spikes
  double spike_length_std_frames = 16.0;
  int min_spike_frames = 1;
  int block_frames = 16;
  bool spike_top_joint = false;  // may the topmost feature joint (Hips: the heading) spike?

  // `--noise paper`: random (corrected) + spikes; `--noise random`: random alone.
  static std::optional<NoiseConfig> FromPreset(std::string_view name);
  // Throws InputError("noise", ...) naming the bad field.
  void Check() const;
};

// A clean motion spikes can borrow from: frames x num_angles values.
struct AngleClip {
  const double* angles = nullptr;
  int frames = 0;
};

// Adds random noise of standard deviation `sigma_deg` to `frames` angle vectors in place.
void AddRandomNoise(const ChannelLayout& layout, RandomNoiseKind kind, double sigma_deg,
                    double* angles, int frames, Rng& rng);

// Adds the spikes that start in frames [block_begin, block_end) of `angles` (frames x
// num_angles); they may run on up to `frames`. Donors come from `donors` except index
// `exclude` (the motion being corrupted; -1 for none; with a single donor, it is used).
// Sets spike_mask[t * num_angles + a] = 1 for every replaced angle (when non-null).
// Returns the number of spikes.
int AddSpikes(const ChannelLayout& layout, const NoiseConfig& config, Span<const AngleClip> donors,
              int exclude, double* angles, int frames, int block_begin, int block_end,
              uint8_t* spike_mask, Rng& rng);

// What CorruptAngles did.
struct NoiseRecord {
  double sigma_deg = 0.0;
  int spikes = 0;
};

// The whole process on a sequence: sigma drawn once, spikes per block, then random noise on
// frames [noise_begin, frames) (earlier frames only carry spikes into the rest; pass 0 for a
// whole file). spike_mask (frames x num_angles) may be null.
NoiseRecord CorruptAngles(const ChannelLayout& layout, const NoiseConfig& config,
                          Span<const AngleClip> donors, int exclude, double* angles, int frames,
                          int noise_begin, uint8_t* spike_mask, Rng& rng);

}  // namespace mocap
