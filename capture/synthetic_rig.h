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
//
// Several performers (the constructor that takes a list; capture/synthetic_rig.h's "people"):
//  - placement: performer i's mean root position (horizontally) goes to a place on a circle
//    around the volume centre, neighbours spacing_m apart (angle first_angle + 360 i / N;
//    one performer: the centre, as above). Each clip is body-scaled first (bone offsets, the
//    keypoint map's offsets and every position channel times the scale: the same motion,
//    a smaller or larger body; FK positions scale about the floor) and played from its own
//    start frame. With `crossing`, every second performer that travels (root range > 0.25 m)
//    is turned (a yaw of its root, through its root channels) so that it walks perpendicular
//    to the previous travelling performer: with places near the centre and walks longer than
//    the spacing, their paths cross. The others keep their file's heading.
//  - separation: performer 0 is placed first, then each next one takes the first candidate
//    (start frame k/8 of its clip, k = 0..7; then its place moved sideways by a third of a
//    ring step; then the ring radius times 1.5, 2, 3) whose root (horizontally) stays at least
//    min_separation_m from every performer placed before it at every frame of the check: the
//    clips' common period (lcm of the clip lengths, at most kSynthSeparationCheckFrames
//    frames; without looping, performer 0's clip). No candidate: InputError naming
//    min_separation_m.
//  - the ring radius (radius_m 0) fits everyone: the largest distance of a performer's path
//    from the centre + 3 m, at least 4 m.
//  - per view, one detection per performer (slots in performer order, then the visible
//    distractor, then a ghost), then: detections with no detected keypoint left out (a
//    detector reports nobody there), the rest shuffled (`shuffle`), detector track ids 0.
//    SynthFrame::detection_person tells who each detection is.
//  - inter-person occlusion (realistic detector, `occlusion`): a keypoint whose ray to the
//    camera passes through a capsule of another performer's bones (the same capsules and
//    criterion as self-occlusion) is occluded: same episodes, drop probability, error and
//    confidence factors, kSynthOccluded for performer 0.
//  - ghosts: per view and frame with ghost_rate, one extra detection that is nobody: a random
//    performer's pose at a random clip frame, projected into that view, rescaled (0.7..1.3)
//    and moved to a random place in the image, each keypoint kept with a probability of
//    0.5..1, confidence 0.15..0.55, noise 2 % of its height. Drawn per view independently, so
//    no two views agree on it.
//  - performer 0 keeps everything the single subject has (corruption flags, spikes, swaps, the
//    camera's noise streams); performers 1.. get their own noise, dropout and swap streams
//    per camera (no spikes), so adding performers leaves performer 0's draws alone (its noise
//    still changes through its place and through others hiding it). Spikes take a limb from
//    the distractor when there is one, else from the performer nearest to performer 0.
//  - with one performer and ghost_rate 0 none of this applies: the frames are those of the
//    single-subject rig, bit for bit.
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

// The floor point (y = 0) a calibrated rig looks at: the point nearest every camera's optical
// axis (least squares), dropped to the floor; the mean of the camera centres' when the axes
// are parallel. Throws InputError (source "synthetic rig") for fewer than 2 cameras, or a
// world that is not y up (mocap's: the floor is y = 0): the cameras' image "up" must point
// within 45 degrees of +y on average.
Eigen::Vector3d RigVolumeCentre(const Rig& rig);

// A calibrated rig in mocap's world: turned so that the calibration world's up is +y, the floor
// the plane through its origin (where a floor calibration puts it). Up is the world axis (+x,
// -x, ..., -z) that the cameras' image up (camera -y) points along on average; `up_axis` gets
// its name ("+z" for Pose2Sim's and most floor calibrations, "+y" when there was nothing to
// turn). Throws InputError (source "synthetic rig") for fewer than 2 cameras, or when no axis
// is within 45 degrees of that mean (cameras rolled every way, or looking straight down).
Rig YUpRig(const Rig& rig, std::string* up_axis);

// A calibration file (ReadCalibration) for the synthetic rig to film with: turned y up
// (YUpRig) and checked for a volume to film (RigVolumeCentre). Throws InputError naming the
// file, also for more than 32 cameras (the pipeline's most).
Rig ReadSyntheticRigCalibration(const std::string& path, std::string* up_axis);

// Performers of a rig with several people (see the header comment).
struct SynthPeopleConfig {
  // Body scale per performer (cycled when shorter than the performer count; empty: all 1):
  // every bone offset and the root's translation scaled about the floor, so a 0.8 body is a
  // smaller person with the same motion shape. Each in [0.3, 3].
  std::vector<double> body_scales;
  double spacing_m = 1.6;         // distance between neighbouring performers' places; > 0
  bool crossing = true;           // some walking paths cross
  double min_separation_m = 0.6;  // closest approach of two performers' roots (hip centre)
  double ghost_rate = 0.0;        // per view and frame: chance of a ghost detection (nobody)
  bool shuffle = true;            // detections in random order per view and frame
  bool occlusion = true;          // realistic detector: people hide each other

  double body_scale(int performer) const {
    return body_scales.empty() ? 1.0 : body_scales[performer % body_scales.size()];
  }
  void Check() const;  // throws InputError (source "synthetic rig") naming the field
};

// The separation check covers at most this many frames of the clips' common period.
inline constexpr int kSynthSeparationCheckFrames = 20000;
// A performer is seen by a camera where at least this many of its keypoints are detected.
inline constexpr int kSynthSeenKeypoints = 6;

struct SyntheticRigConfig {
  RingRigConfig ring;
  // A calibrated rig's cameras instead of the ring (ring's geometry then unused): the
  // performers are placed around RigVolumeCentre, and the white detector's noise is scaled to
  // the cameras' mean horizontal distance from it.
  std::optional<Rig> cameras;
  SynthNoiseConfig noise;
  SynthPeopleConfig people;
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

// One performer's ground truth in a frame.
struct SynthPerson {
  std::vector<double> channels;              // file units, placed, body-scaled
  std::vector<Eigen::Vector3d> keypoints_m;  // NaN for unbound keypoints
  // Delivered cameras in which this person's detection has >= kSynthSeenKeypoints detected
  // keypoints (observability).
  int views_seen = 0;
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
                                    // (performer 0's)
  int active_spikes = 0;
  // Every performer, in performer order (with one performer: the subject, as above).
  std::vector<SynthPerson> people;
  // Per camera, per detected person in views[c]: the performer, -1 for a ghost or the
  // distractor.
  std::vector<std::vector<int>> detection_person;
};

class SyntheticRig {
 public:
  // Without a distractor there are no spikes and nobody to make visible. Throws InputError
  // for a bad configuration, an empty clip, or maps of different layouts.
  SyntheticRig(SynthMotion subject, std::optional<SynthMotion> distractor,
               const SyntheticRigConfig& config);
  // Several performers (at least one; the first is "the subject" of the accessors above and
  // of SynthFrame's channels, keypoints_m and corruption). The distractor stays optional:
  // without it spikes take limbs from the performer nearest to performer 0. Throws
  // InputError as above, for maps of different layouts, and when no placement keeps the
  // performers min_separation_m apart.
  SyntheticRig(std::vector<SynthMotion> performers, std::optional<SynthMotion> distractor,
               const SyntheticRigConfig& config);
  ~SyntheticRig();

  const Rig& rig() const { return rig_; }
  const KeypointLayout& layout() const { return *subject().map.layout; }
  // The subject's skeleton (as in the file, body-scaled) and clip.
  const Skeleton& skeleton() const { return subject().bvh.skeleton; }
  const SynthMotion& subject() const { return performer(0); }
  double frame_time_s() const { return subject().bvh.motion.frame_time_s; }
  int64_t frame_period_ns() const { return frame_period_ns_; }
  int clip_frames() const { return subject().bvh.motion.num_frames; }
  double radius_m() const { return radius_m_; }
  // Horizontal shift applied to the subject (metres, y = 0).
  const Eigen::Vector3d& subject_shift_m() const { return subject_shift_m_; }

  int num_performers() const;
  // Performer i's motion and map (body-scaled; its skeleton is what its channels animate).
  const SynthMotion& performer(int i) const;
  const Skeleton& performer_skeleton(int i) const { return performer(i).bvh.skeleton; }
  double body_scale(int i) const;
  // Where performer i's mean root position was put (floor, metres), its turn about the
  // vertical (degrees) and the clip frame it plays at rig frame 0.
  Eigen::Vector3d performer_place_m(int i) const;
  double performer_yaw_deg(int i) const;
  int performer_start_frame(int i) const;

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
  struct Performer;
  struct NoiseState;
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
    int performer = -1;    // whose body it is (-1: the distractor, hidden by nobody else)
    uint32_t not_own = 0;  // keypoints taken from someone else (spikes): not tested
  };

  void Precompute(const SynthMotion& motion, const Eigen::Vector3d& shift_m,
                  std::vector<std::vector<Eigen::Vector3d>>* keypoints) const;
  // Places performer p (motion already body-scaled): yaw about the vertical, then shift.
  void PlacePerformer(Performer* p, double yaw_deg, const Eigen::Vector3d& shift_m) const;
  // Chooses every performer's place, turn and start frame (see the header comment).
  void PlacePerformers();
  void SetUpRealistic();
  void StepSpikes();
  // Frame-level state: truth, spikes, the spike source's points (returned; null without
  // one: the distractor, or the performer nearest to performer 0).
  const std::vector<Eigen::Vector3d>* BeginFrame(int64_t i, int f, SynthFrame* out);
  // Delivery, arrival and swap state of camera c for this frame; true when swapped.
  bool StepView(int c, const SynthFrame& frame, CameraFrame2D* view, uint8_t* delivered);
  // Detector noise for the detection in slot `slot` of camera c's view, drawn from `ns`
  // (its state for person `state_person`); corruption flags are kept for slot 0.
  void WhiteKeypoints(int c, int slot, NoiseState& ns, const std::vector<Eigen::Vector2d>& px,
                      const std::vector<double>& depth, SynthFrame* out);
  void RealisticKeypoints(int c, int slot, NoiseState& ns, int state_person, const PersonView& view,
                          SynthFrame* out);
  void ApplySwap(int c, int slot, SynthFrame* out) const;
  // Fills slot `slot` of camera c's view with a ghost (fixed draws); false: no ghost.
  bool Ghost(int c, int slot, SynthFrame* out);
  // Leaves out the empty detections of camera c's view and shuffles the rest (multi-person).
  void CompactAndShuffle(int c, SynthFrame* out);
  // True when `point` (of performer `self`) is hidden from camera c behind another
  // performer's capsules this frame.
  bool OccludedByOthers(int c, int self, const Eigen::Vector3d& point) const;
  // The vertical extent (pixels) of the projections in front of the camera, at least 1.
  double ImageHeightPx(const std::vector<Eigen::Vector2d>& px,
                       const std::vector<double>& depth) const;
  // True when keypoint k is hidden from camera c behind a capsule of `points`.
  bool Occluded(int c, const std::vector<Eigen::Vector3d>& points, int k) const;
  // Size (pixels) of camera c's systematic offset for a person with these points.
  double OffsetPx(int c, const std::vector<Eigen::Vector3d>& points, double height_px) const;

  std::vector<Performer> performers_;  // [0]: the subject
  std::optional<SynthMotion> distractor_;
  SyntheticRigConfig config_;
  Rig rig_;
  double radius_m_ = 0.0;
  Eigen::Vector3d subject_shift_m_ = Eigen::Vector3d::Zero();
  int64_t frame_period_ns_ = 0;
  bool multi_ = false;  // several performers or ghosts: slots, compaction, shuffle
  std::vector<std::vector<Eigen::Vector3d>> distractor_kp_;  // per distractor frame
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
  std::vector<int> performer_frame_;  // this frame's clip frame per performer
  // Performers 1..: this camera's projections; per performer its bounding sphere this frame.
  std::vector<std::vector<Eigen::Vector2d>> performer_px_;
  std::vector<std::vector<double>> performer_depth_;
  std::vector<Eigen::Vector3d> bound_centre_m_;
  std::vector<double> bound_radius_m_;
  std::vector<Eigen::Vector2d> ghost_px_;
  std::vector<double> ghost_depth_;
  std::vector<Keypoint2D> shuffle_keypoints_;
  std::vector<int> slot_person_, kept_slots_;
  // The subject's view with spiked keypoints taken from the distractor.
  std::vector<Eigen::Vector2d> mixed_px_;
  std::vector<double> mixed_depth_;
  std::vector<Eigen::Vector3d> mixed_points_;
};

}  // namespace mocap
