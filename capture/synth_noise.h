// The synthetic rig's detector model (capture/synthetic_rig.h documents each process): plain
// data, so a configuration can hold it without Eigen or the rig.
#pragma once

#include <algorithm>
#include <optional>
#include <string>

namespace mocap {

enum class SynthDetector { kWhite, kRealistic };
const char* SynthDetectorName(SynthDetector detector);
// "white" or "realistic"; nullopt otherwise.
std::optional<SynthDetector> ParseSynthDetector(const std::string& name);

// The realistic detector's per-keypoint error factors (by keypoint name; 1 for the rest).
struct SynthKeypointFactors {
  double face = 1.0;  // nose, eyes, ears, head, neck
  double shoulder = 1.0;
  double elbow = 1.05;
  double wrist = 0.75;
  double hip = 1.5;
  double knee = 1.0;
  double ankle = 0.95;
  double foot = 1.0;  // toes, heels
};

// The realistic preset's dropout and swap rates (SynthNoiseConfig::Realistic).
inline constexpr double kRealisticDropoutProb = 0.005;
inline constexpr double kRealisticSwapProb = 0.001;

struct SynthNoiseConfig {
  SynthDetector detector = SynthDetector::kWhite;
  double noise_scale = 1.0;  // multiplies every error (both detectors); > 0

  // White detector.
  double pixel_sigma_px = 1.0;
  double sigma_spread = 0.3;
  double confidence_sigma_px = 0;  // 0: max(3 px, 1.5 pixel_sigma_px)
  double confidence_sigma() const {
    const double sigma = pixel_sigma_px * noise_scale;
    return confidence_sigma_px > 0 ? confidence_sigma_px : std::max(3.0, 1.5 * sigma);
  }

  // Realistic detector (fractions of the person's image height h).
  double error_height_frac = 0.015;  // sigma per axis of the random error; > 0
  SynthKeypointFactors keypoint_factors;
  double drift_share = 0.97;  // share of the variance in the AR(1) drift, [0, 1]
  double drift_time_s = 0.3;  // the drift's correlation time; > 0
  double offset_front_frac = 0.004;  // per-camera offset seen from the front
  double offset_back_frac = 0.018;   // ... and from behind
  double gross_rate = 0.0008;        // per keypoint view and frame: a gross error starts
  int gross_max_frames = 4;
  double gross_min_frac = 0.1;
  double gross_max_frac = 0.25;
  double occluded_drop_prob = 0.25;  // per occlusion episode: dropped while it lasts
  double occluded_error_factor = 1.5;
  double occluded_confidence_factor = 0.95;
  double torso_radius_m = 0.12;  // capsules of the occlusion test
  double limb_radius_m = 0.05;
  double confidence_mean = 0.8;
  double confidence_spread = 0.1;
  double confidence_error_slope = 0.01;

  // Both detectors.
  double dropout_prob = 0.02;  // per keypoint and view
  double swap_prob = 0.003;    // per view and frame: a swap starts
  int swap_max_frames = 5;
  double spike_rate = 0.02;  // per frame: a spike starts (while fewer than max_spikes)
  double spike_duration_sigma_frames = 16.0;
  int max_spikes = 3;
  int max_spike_views = 2;
  double frame_drop_prob = 0.005;  // per view and frame
  double latency_ms = 8.0;
  double jitter_ms = 3.0;
  bool distractor_visible = false;  // also report the distractor as a second person per view
  double distractor_offset_m = 1.5;

  void Check() const;  // throws InputError (source "synthetic rig") naming the field
  // Every process off: exact projections, every frame delivered on time.
  static SynthNoiseConfig None();
  // The realistic detector with its defaults (the other processes as the struct's).
  static SynthNoiseConfig Realistic();
};

}  // namespace mocap
