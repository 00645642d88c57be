// A synthetic capture rig standing in for cameras and 2D detectors: BVH motion through
// forward kinematics and a keypoint map to 3D keypoints, projected into a ring of cameras,
// with the noise real detectors make. Every frame comes with its ground truth.
//
// World frame: Y up, metres, floor at y = 0 (BVH's frame). The subject is moved
// horizontally so that its mean root position over the clip sits at the volume centre. A
// second, distractor motion walks beside it: every frame its root is put
// `distractor_offset_m` to the side of the subject's (perpendicular to the subject's main
// direction of travel), its own motion played half a clip ahead. It is the source of
// mis-association spikes.
//
// Noise, per camera and keypoint, in one of two detector models (SynthNoiseConfig::detector);
// noise_scale multiplies every error of either:
//
// `white` (the rig's first model):
//  - Gaussian pixel noise, sigma = pixel_sigma_px * (depth / reference depth) * exp(spread * n)
//    (n ~ N(0, 1) per keypoint): farther points are noisier, and some keypoints more than others;
//  - confidence = exp(-sigma^2 / (2 s^2)) (at least 0.01), s = confidence_sigma_px, by default
//    the larger of 3 px and 1.5 pixel_sigma_px: a keypoint noisier than the detector's usual
//    reports a lower confidence, as a heatmap would, while the detector's usual error reports
//    the same confidence (0.8 from 2 px up) at any noise level. This confidence is computed
//    from the injected sigma: an oracle no real detector has.
//
// `realistic` (the default of the commands and of mocapd; figures measured on a real
// 4-camera take, BlazePose, docs/mocapd.md): errors are fractions of the person's image height
// h (the vertical extent of the subject's projected keypoints in that view), so a farther
// person has a smaller error in pixels, as with a detector that works on a crop:
//  - sigma_k = error_height_frac * h * factor(k) per axis (per-keypoint factors: wrists lower,
//    hips higher), split into a drift and a white part: drift_share of the variance is an
//    AR(1) process per (camera, person, keypoint), e_t = rho e_{t-1} + sqrt(1 - rho^2) sigma n,
//    rho = exp(-dt / drift_time_s) (the same drift in seconds at 30, 60 or 120 fps), the rest
//    white;
//  - a per-camera systematic offset: a fixed direction per camera (drawn from the seed), of
//    size h * (offset_front_frac + (offset_back_frac - offset_front_frac) * (1 - cos a) / 2),
//    a the angle between the subject's facing direction and the camera: larger from behind;
//  - gross errors: per keypoint view, one starts with gross_rate per frame and lasts
//    1..gross_max_frames frames, a displacement of gross_min_frac..gross_max_frac of h in a
//    random direction;
//  - self-occlusion: a keypoint whose ray to the camera passes through a capsule around a bone
//    (torso, head, upper and lower limbs; bones ending at the keypoint excluded) in front of it
//    is dropped with occluded_drop_prob, else reported with occluded_error_factor times its
//    error and occluded_confidence_factor times its confidence;
//  - confidence only weakly tied to the error: confidence_mean - confidence_error_slope *
//    min(3, |e| / sigma_k) + confidence_spread * n, clamped to [0.02, 1].
//
// Both models:
//  - dropouts (the keypoint missing, 0, 0, 0), and keypoints outside the image or behind the
//    camera missing;
//  - left/right swaps: a view's left and right keypoints exchanged for 1..swap_max_frames;
//  - mis-association spikes: in 1..max_spike_views views a random limb's keypoints come from
//    the distractor for |N(0, spike_duration_sigma_frames)| frames, at most max_spikes at once;
//  - camera frame drops (a view not delivered) and arrival jitter
//    (arrival = capture + latency + jitter * N(0, 1), never before capture).
// Determinism: every process draws from its own generator (std::mt19937_64 per camera and
// process, the spike process one of its own), seeded from the master seed, and draws the same
// number of values per frame whatever happens; so one seed gives the same frames, and adding
// a camera leaves the other cameras' dropouts, swaps, drops and jitter as they were.
#pragma once

#include <Eigen/Core>
#include <algorithm>
#include <array>
#include <cstdint>
#include <memory>
#include <optional>
#include <random>
#include <string>
#include <vector>

#include "capture/calibration.h"
#include "capture/keypoint_frame.h"
#include "capture/synth_noise.h"
#include "ik/bvh.h"
#include "ik/keypoint_map.h"

namespace mocap {

struct RingRigConfig {
  int num_cameras = 8;
  int width = 1920;
  int height = 1080;
  double focal_px = 1000.0;  // about 88 degrees horizontal field of view
  std::array<double, 5> distortion = {-0.05, 0.01, 0.0005, -0.0003, 0.0};  // mild barrel
  double radius_m = 0.0;  // 0: half the subject's horizontal range + 3 m, at least 4 m
  double camera_height_m = 2.2;
  double target_height_m = 1.0;  // the cameras look at this height above the volume centre
  Eigen::Vector3d centre_m = Eigen::Vector3d::Zero();  // volume centre on the floor
  double first_angle_deg = 0.0;
  std::string name_prefix = "cam_";  // cameras cam_01, cam_02, ...

  void Check() const;  // throws InputError (source "synthetic rig")
};

// N cameras evenly spaced on a circle of `radius_m` (must be > 0 here) around the volume
// centre, at camera_height_m, each looking at the target point.
Rig MakeRingRig(const RingRigConfig& config);

struct SyntheticRigConfig {
  RingRigConfig ring;
  SynthNoiseConfig noise;
  uint64_t seed = 1;
  bool loop = true;           // start the clip again at its end (frame numbers keep counting)
  int64_t start_time_ns = 0;  // capture time of frame 0
};

// A motion and the keypoint map bound to its skeleton.
struct SynthMotion {
  Bvh bvh;
  KeypointMap map;
};
// Reads a BVH file and a keypoint map for its skeleton; errors name the file.
SynthMotion LoadSynthMotion(const std::string& bvh_path, const std::string& keypoint_map_path);

// The shipped defaults, relative to the data folder (data/ in the source tree).
inline constexpr char kDefaultSynthClip[] = "clips/walk_normal.bvh";
inline constexpr char kDefaultSynthKeypointMap[] = "keypoint_maps/bandai_namco_halpe26.yaml";

// What the noise did to one keypoint in one view (bit flags).
enum SynthCorruption : uint8_t {
  kSynthDropout = 1,
  kSynthSwapped = 2,
  kSynthSpike = 4,       // the keypoint is the distractor's
  kSynthOutOfImage = 8,  // outside the image or behind the camera: missing
  kSynthOccluded = 16,   // realistic detector: hidden behind the body (dropped or worse)
};

struct SynthFrame {
  int64_t frame_number = 0;
  int64_t capture_time_ns = 0;
  int clip_frame = 0;
  std::vector<CameraFrame2D> views;  // one per camera; person 0 is the subject
  std::vector<uint8_t> delivered;    // 0: the camera dropped this frame
  // Ground truth: the subject's channel values (file units, placed in the volume) and its
  // 3D keypoints in metres (NaN for keypoints the map leaves unbound).
  std::vector<double> channels;
  std::vector<Eigen::Vector3d> keypoints_m;
  std::vector<uint8_t> corruption;  // camera * num_keypoints + k: SynthCorruption flags
  int active_spikes = 0;
};

class SyntheticRig {
 public:
  // Without a distractor there are no spikes and nobody to make visible. Throws InputError
  // for a bad configuration, an empty clip, or maps of different layouts.
  SyntheticRig(SynthMotion subject, std::optional<SynthMotion> distractor,
               const SyntheticRigConfig& config);
  ~SyntheticRig();

  const Rig& rig() const { return rig_; }
  const KeypointLayout& layout() const { return *subject_.map.layout; }
  // The subject's skeleton (as in the file) and clip.
  const Skeleton& skeleton() const { return subject_.bvh.skeleton; }
  const SynthMotion& subject() const { return subject_; }
  double frame_time_s() const { return subject_.bvh.motion.frame_time_s; }
  int64_t frame_period_ns() const { return frame_period_ns_; }
  int clip_frames() const { return subject_.bvh.motion.num_frames; }
  double radius_m() const { return radius_m_; }
  // Horizontal shift applied to the subject (metres, y = 0).
  const Eigen::Vector3d& subject_shift_m() const { return subject_shift_m_; }

  // The rig the daemon runs when no cameras are configured: the bundled walk (subject and,
  // half a clip ahead, distractor) with the HALPE_26 map, from `data_dir`.
  static SyntheticRig Default(const std::string& data_dir, const SyntheticRigConfig& config = {});

  // The next frame into `out` (buffers reused). False at the end of the clip when not looping.
  bool Next(SynthFrame* out);
  int64_t frames_generated() const { return next_frame_; }

 private:
  struct Spike {
    int limb = 0;
    uint32_t views = 0;
    int frames_left = 0;
  };
  struct CameraStreams;
  // A capsule of the occlusion test: its axis runs between the midpoints of keypoints
  // (a1, a2) and (b1, b2) (a1 == a2: the keypoint itself).
  struct Capsule {
    int a1 = 0, a2 = 0, b1 = 0, b2 = 0;
    double radius_m = 0.0;
  };
  // One person as camera c sees it this frame, for the realistic detector.
  struct PersonView {
    const std::vector<Eigen::Vector2d>* px = nullptr;  // exact projections
    const std::vector<double>* depth = nullptr;
    const std::vector<Eigen::Vector3d>* points = nullptr;  // world, metres
    double height_px = 1.0;                                // the person's image height
    double offset_px = 0.0;                                // the camera's offset, this view
  };

  void Precompute(const SynthMotion& motion, const Eigen::Vector3d& shift_m,
                  std::vector<std::vector<Eigen::Vector3d>>* keypoints) const;
  void SetUpRealistic();
  void StepSpikes();
  // Frame-level state: truth, spikes, the distractor's points (returned; null without one).
  const std::vector<Eigen::Vector3d>* BeginFrame(int64_t i, int f, SynthFrame* out);
  // Delivery, arrival and swap state of camera c for this frame; true when swapped.
  bool StepView(int c, const SynthFrame& frame, CameraFrame2D* view, uint8_t* delivered);
  void WhiteKeypoints(int c, int person, const std::vector<Eigen::Vector2d>& px,
                      const std::vector<double>& depth, SynthFrame* out);
  void RealisticKeypoints(int c, int person, const PersonView& view, SynthFrame* out);
  void ApplySwap(int c, SynthFrame* out) const;
  // The vertical extent (pixels) of the projections in front of the camera, at least 1.
  double ImageHeightPx(const std::vector<Eigen::Vector2d>& px,
                       const std::vector<double>& depth) const;
  // True when keypoint k is hidden from camera c behind a capsule of `points`.
  bool Occluded(int c, const std::vector<Eigen::Vector3d>& points, int k) const;
  // Size (pixels) of camera c's systematic offset for a person with these points.
  double OffsetPx(int c, const std::vector<Eigen::Vector3d>& points, double height_px) const;

  SynthMotion subject_;
  std::optional<SynthMotion> distractor_;
  SyntheticRigConfig config_;
  Rig rig_;
  double radius_m_ = 0.0;
  Eigen::Vector3d subject_shift_m_ = Eigen::Vector3d::Zero();
  int64_t frame_period_ns_ = 0;
  std::vector<std::vector<double>> channels_;                // per clip frame, placed
  std::vector<std::vector<Eigen::Vector3d>> subject_kp_;     // per clip frame
  std::vector<std::vector<Eigen::Vector3d>> distractor_kp_;  // per distractor frame
  std::vector<Eigen::Vector3d> subject_root_m_;              // per clip frame, placed
  std::vector<Eigen::Vector3d> distractor_root_m_;           // per distractor frame
  Eigen::Vector3d distractor_offset_m_ = Eigen::Vector3d::Zero();
  std::vector<std::vector<int>> limbs_;  // keypoint indices per limb
  std::vector<double> keypoint_factor_;  // realistic: per keypoint
  std::vector<Capsule> capsules_;        // realistic: the occlusion test's bodies
  std::vector<Eigen::Vector3d> camera_centres_;
  int left_hip_ = -1, right_hip_ = -1, left_shoulder_ = -1, right_shoulder_ = -1;
  std::vector<CameraStreams> streams_;
  std::mt19937_64 spike_rng_;
  std::vector<Spike> spikes_;
  int64_t next_frame_ = 0;
  // Per-frame buffers.
  std::vector<Eigen::Vector2d> subject_px_, distractor_px_;
  std::vector<double> subject_depth_, distractor_depth_;
  std::vector<Eigen::Vector3d> distractor_points_;
  // The subject's view with spiked keypoints taken from the distractor.
  std::vector<Eigen::Vector2d> mixed_px_;
  std::vector<double> mixed_depth_;
  std::vector<Eigen::Vector3d> mixed_points_;
};

}  // namespace mocap
