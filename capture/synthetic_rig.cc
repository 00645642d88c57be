#include "capture/synthetic_rig.h"

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <Eigen/LU>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

#include "ik/fk.h"
#include "ik/input_error.h"
#include "ik/rotation.h"

namespace mocap {
namespace {

constexpr double kPi = 3.14159265358979323846;
const std::string kSource = "synthetic rig";

// SplitMix64: turns (seed, camera, process) into well-spread generator seeds.
uint64_t SplitMix(uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

uint64_t StreamSeed(uint64_t seed, int camera, int process) {
  return SplitMix(SplitMix(seed) ^ SplitMix(0x1000ull * static_cast<uint64_t>(camera + 1) +
                                            static_cast<uint64_t>(process)));
}

// Own uniform and normal draws (not <random>'s distributions, whose algorithms differ
// between standard libraries): the same seed gives the same frames everywhere.
double Uniform(std::mt19937_64& rng) { return static_cast<double>(rng() >> 11) * 0x1.0p-53; }

double Normal(std::mt19937_64& rng) {
  const double u1 = 1.0 - Uniform(rng);  // (0, 1]
  const double u2 = Uniform(rng);
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * kPi * u2);
}

void CheckProbability(double p, const std::string& field) {
  if (!(p >= 0.0 && p <= 1.0))
    throw InputError(kSource, field + ": " + std::to_string(p) + " is not a probability in [0, 1]");
}

void CheckNonNegative(double v, const std::string& field) {
  if (!(v >= 0.0) || !std::isfinite(v))
    throw InputError(kSource, field + ": must be a finite number >= 0");
}

bool Contains(const std::string& s, const char* part) { return s.find(part) != std::string::npos; }

// Keypoint groups a spike can take from the distractor: arms, legs, head.
std::vector<std::vector<int>> Limbs(const KeypointLayout& layout) {
  std::vector<std::vector<int>> limbs(5);
  for (int k = 0; k < layout.size(); ++k) {
    const std::string& n = layout.keypoints[k];
    const bool left = n.rfind("left_", 0) == 0;
    const bool right = n.rfind("right_", 0) == 0;
    const bool arm = Contains(n, "shoulder") || Contains(n, "elbow") || Contains(n, "wrist");
    const bool leg = Contains(n, "hip") || Contains(n, "knee") || Contains(n, "ankle") ||
                     Contains(n, "heel") || Contains(n, "toe");
    const bool head =
        Contains(n, "nose") || Contains(n, "eye") || Contains(n, "ear") || n == "head";
    if (arm && left) limbs[0].push_back(k);
    if (arm && right) limbs[1].push_back(k);
    if (leg && left) limbs[2].push_back(k);
    if (leg && right) limbs[3].push_back(k);
    if (head) limbs[4].push_back(k);
  }
  limbs.erase(std::remove_if(limbs.begin(), limbs.end(),
                             [](const std::vector<int>& l) { return l.empty(); }),
              limbs.end());
  return limbs;
}

// Root positions over a clip, in metres: joint 0's, or, when joint 0 stays put (the shared
// data's joint_Root), those of the first joint below it with position channels (Hips).
std::vector<Eigen::Vector3d> RootPath(const SynthMotion& m) {
  const Skeleton& s = m.bvh.skeleton;
  std::vector<Eigen::Vector3d> path(m.bvh.motion.num_frames);
  WorldPose world;
  auto fill = [&](int joint) {
    for (int f = 0; f < m.bvh.motion.num_frames; ++f) {
      ForwardKinematics(s, m.bvh.motion.frame(f), &world);
      path[f] = world.position[joint] * m.map.skeleton_unit_m;
    }
  };
  fill(0);
  bool moves = false;
  for (const Eigen::Vector3d& p : path) moves |= (p - path.front()).norm() > 1e-9;
  if (!moves) {
    for (int j = 1; j < s.num_joints(); ++j) {
      if (s.channels(j).has_position()) {
        fill(j);
        break;
      }
    }
  }
  return path;
}

Eigen::Vector3d MeanHorizontal(const std::vector<Eigen::Vector3d>& path) {
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  for (const Eigen::Vector3d& p : path) mean += p;
  mean /= static_cast<double>(path.size());
  mean.y() = 0.0;
  return mean;
}

// The same motion on a body `scale` times as large: bone offsets, the map's offsets and every
// position channel scaled, so forward kinematics gives every position times `scale`.
void ScaleMotion(double scale, SynthMotion* m) {
  Skeleton& s = m->bvh.skeleton;
  std::vector<Eigen::Vector3d> offsets(s.num_joints());
  for (int j = 0; j < s.num_joints(); ++j) offsets[j] = scale * s.offset(j);
  s = s.WithOffsets(offsets);
  for (KeypointBinding& b : m->map.bindings) b.offset *= scale;
  Motion& motion = m->bvh.motion;
  for (int j = 0; j < s.num_joints(); ++j) {
    const JointChannels& c = s.channels(j);
    if (!c.has_position()) continue;
    for (int f = 0; f < motion.num_frames; ++f) {
      for (int a = 0; a < 3; ++a) motion.frame(f)[c.position[a]] *= scale;
    }
  }
}

// Heading of a horizontal direction: the angle a turn about +Y adds to it (degrees).
double HeadingDeg(const Eigen::Vector2d& xz) { return std::atan2(xz.x(), xz.y()) * 180.0 / kPi; }

int64_t Lcm(int64_t a, int64_t b, int64_t cap) {
  int64_t x = a, y = b;
  while (y != 0) x = std::exchange(y, x % y);
  const int64_t l = a / x;
  return l > cap / b ? cap : std::min(cap, l * b);
}

// The realistic detector's error factor of a keypoint, by its name.
double KeypointFactor(const std::string& n, const SynthKeypointFactors& f) {
  if (Contains(n, "wrist")) return f.wrist;
  if (Contains(n, "elbow")) return f.elbow;
  if (Contains(n, "shoulder")) return f.shoulder;
  if (Contains(n, "hip")) return f.hip;
  if (Contains(n, "knee")) return f.knee;
  if (Contains(n, "ankle")) return f.ankle;
  if (Contains(n, "toe") || Contains(n, "heel")) return f.foot;
  if (Contains(n, "nose") || Contains(n, "eye") || Contains(n, "ear") || n == "head" || n == "neck")
    return f.face;
  return 1.0;
}

// Parameters (s on p0-p1, t on q0-q1, both clamped to [0, 1]) of the closest points of two
// segments.
void ClosestOnSegments(const Eigen::Vector3d& p0, const Eigen::Vector3d& p1,
                       const Eigen::Vector3d& q0, const Eigen::Vector3d& q1, double* s, double* t) {
  const Eigen::Vector3d d1 = p1 - p0, d2 = q1 - q0, r = p0 - q0;
  const double a = d1.squaredNorm(), e = d2.squaredNorm(), f = d2.dot(r);
  constexpr double kEps = 1e-12;
  if (a <= kEps && e <= kEps) {
    *s = *t = 0.0;
    return;
  }
  if (a <= kEps) {
    *s = 0.0;
    *t = std::clamp(f / e, 0.0, 1.0);
    return;
  }
  const double c = d1.dot(r);
  if (e <= kEps) {
    *t = 0.0;
    *s = std::clamp(-c / a, 0.0, 1.0);
    return;
  }
  const double b = d1.dot(d2), denom = a * e - b * b;
  *s = denom > kEps ? std::clamp((b * f - c * e) / denom, 0.0, 1.0) : 0.0;
  *t = (b * *s + f) / e;
  if (*t < 0.0) {
    *t = 0.0;
    *s = std::clamp(-c / a, 0.0, 1.0);
  } else if (*t > 1.0) {
    *t = 1.0;
    *s = std::clamp((b - c) / a, 0.0, 1.0);
  }
}

}  // namespace

const char* SynthDetectorName(SynthDetector detector) {
  return detector == SynthDetector::kWhite ? "white" : "realistic";
}

std::optional<SynthDetector> ParseSynthDetector(const std::string& name) {
  if (name == "white") return SynthDetector::kWhite;
  if (name == "realistic") return SynthDetector::kRealistic;
  return std::nullopt;
}

struct SyntheticRig::Performer {
  SynthMotion motion;  // body-scaled; its skeleton is the one its channels animate
  double scale = 1.0;
  double yaw_deg = 0.0;
  Eigen::Vector3d place_m = Eigen::Vector3d::Zero();
  Eigen::Vector3d shift_m = Eigen::Vector3d::Zero();  // after the turn
  int start_frame = 0;
  // The body-scaled root path before placement, its horizontal mean, largest distance from
  // it and scatter.
  std::vector<Eigen::Vector3d> path_m;
  Eigen::Vector3d mean_m = Eigen::Vector3d::Zero();
  double range_m = 0.0;
  Eigen::Matrix2d scatter = Eigen::Matrix2d::Zero();
  // Per clip frame, placed.
  std::vector<std::vector<double>> channels;
  std::vector<std::vector<Eigen::Vector3d>> keypoints;
  std::vector<Eigen::Vector3d> root_m;
};

// The noise processes of one person stream in one camera.
struct SyntheticRig::NoiseState {
  std::mt19937_64 noise, dropout, realistic;
  // Realistic detector: per (person, keypoint) the drift (in units of its sigma) and the
  // gross error under way.
  std::vector<Eigen::Vector2d> drift;
  std::vector<Eigen::Vector2d> gross_px;
  std::vector<int> gross_left;
  // Occlusion episodes: 0 visible, 1 hidden and reported, 2 hidden and dropped (decided when
  // the episode starts, kept until it ends: a detector misses a hidden point for a while).
  std::vector<uint8_t> occlusion;

  void Reset(int n) {
    drift.assign(n, Eigen::Vector2d::Zero());
    gross_px.assign(n, Eigen::Vector2d::Zero());
    gross_left.assign(n, 0);
    occlusion.assign(n, 0);
  }
};

struct SyntheticRig::CameraStreams {
  NoiseState main;                     // the subject (person 0) and the distractor (person 1)
  std::vector<NoiseState> performers;  // performers 1..: their own streams
  std::mt19937_64 swap, drop, jitter, ghost, shuffle;
  std::vector<std::mt19937_64> performer_swap;  // performers 1..
  std::vector<int> performer_swap_left;
  int swap_left = 0;
  // Realistic detector: the offset's direction.
  Eigen::Vector2d offset_direction = Eigen::Vector2d::UnitX();
  bool drift_started = false;
};

void RingRigConfig::Check() const {
  if (num_cameras < 2 || num_cameras > 32)
    throw InputError(kSource, "cameras: " + std::to_string(num_cameras) + " is not in 2..32");
  if (width <= 0 || height <= 0) throw InputError(kSource, "image size must be positive");
  if (!(focal_px > 0.0)) throw InputError(kSource, "focal_px: must be positive");
  if (!(radius_m >= 0.0)) throw InputError(kSource, "radius_m: must not be negative");
  for (double d : distortion) {
    if (!std::isfinite(d)) throw InputError(kSource, "distortion: not finite");
  }
}

Eigen::Vector3d RigVolumeCentre(const Rig& rig) {
  if (rig.size() < 2)
    throw InputError(kSource, "the calibration has " + std::to_string(rig.size()) +
                                  " camera(s); a rig needs at least 2");
  Eigen::Matrix3d a = Eigen::Matrix3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero(), centres = Eigen::Vector3d::Zero();
  double up = 0.0;
  for (const Camera& c : rig.cameras) {
    const Eigen::Matrix3d r = c.Rotation();  // world to camera
    const Eigen::Vector3d axis = r.row(2).transpose();
    up -= r(1, 1) / rig.size();  // the image's up (camera -y) along world +y
    const Eigen::Matrix3d off_axis = Eigen::Matrix3d::Identity() - axis * axis.transpose();
    a += off_axis;
    b += off_axis * c.Centre();
    centres += c.Centre() / rig.size();
  }
  if (!(up > std::cos(kPi / 4))) {
    char why[160];
    std::snprintf(why, sizeof why,
                  "the calibration's cameras do not stand upright in a y-up world (their image "
                  "up is %.0f degrees from +y on average)",
                  std::acos(std::clamp(up, -1.0, 1.0)) * 180 / kPi);
    throw InputError(kSource, std::string(why) + ": mocap's world is y up, the floor at y = 0");
  }
  const Eigen::FullPivLU<Eigen::Matrix3d> lu(a);
  Eigen::Vector3d at = centres;
  if (lu.rank() == 3) at = lu.solve(b);
  return Eigen::Vector3d(at.x(), 0.0, at.z());
}

Rig YUpRig(const Rig& rig, std::string* up_axis) {
  if (rig.size() < 2)
    throw InputError(kSource, "the calibration has " + std::to_string(rig.size()) +
                                  " camera(s); a rig needs at least 2");
  Eigen::Vector3d up = Eigen::Vector3d::Zero();  // the cameras' mean image up in the world
  for (const Camera& c : rig.cameras) up -= c.Rotation().row(1).transpose() / rig.size();
  int axis = 0;
  up.cwiseAbs().maxCoeff(&axis);
  Eigen::Vector3d world_up = Eigen::Vector3d::Zero();
  world_up[axis] = up[axis] < 0 ? -1.0 : 1.0;
  if (!(up.dot(world_up) > std::cos(kPi / 4))) {
    char why[200];
    std::snprintf(why, sizeof why,
                  "no axis of the calibration's world is up: the cameras' image up is on "
                  "average (%.2f, %.2f, %.2f), more than 45 degrees from every axis",
                  up.x(), up.y(), up.z());
    throw InputError(kSource, why);
  }
  *up_axis = std::string(world_up[axis] > 0 ? "+" : "-") + "xyz"[axis];
  const Eigen::Matrix3d y_up_from_world =
      Eigen::Quaterniond::FromTwoVectors(world_up, Eigen::Vector3d::UnitY()).toRotationMatrix();
  Rig turned = rig;
  for (Camera& c : turned.cameras) {
    const Eigen::Vector3d centre = y_up_from_world * c.Centre();
    SetRotation(c.Rotation() * y_up_from_world.transpose(), &c);
    c.translation_m = -c.Rotation() * centre;
  }
  return turned;
}

Rig ReadSyntheticRigCalibration(const std::string& path, std::string* up_axis) {
  const Rig calibrated = ReadCalibration(path);
  if (calibrated.size() > 32) {  // the triangulation's and the assembler's limit
    throw InputError(path, "the calibration has " + std::to_string(calibrated.size()) +
                               " cameras; mocap takes at most 32");
  }
  try {
    Rig rig = YUpRig(calibrated, up_axis);
    RigVolumeCentre(rig);
    return rig;
  } catch (const InputError& e) {
    throw InputError(path, e.what());
  }
}

Rig MakeRingRig(const RingRigConfig& config) {
  config.Check();
  MOCAP_CHECK(config.radius_m > 0.0);
  Rig rig;
  const Eigen::Vector3d up = Eigen::Vector3d::UnitY();
  const Eigen::Vector3d target = config.centre_m + config.target_height_m * up;
  for (int i = 0; i < config.num_cameras; ++i) {
    const double angle = (config.first_angle_deg + 360.0 * i / config.num_cameras) * kPi / 180.0;
    const Eigen::Vector3d position =
        config.centre_m + Eigen::Vector3d(config.radius_m * std::cos(angle), config.camera_height_m,
                                          config.radius_m * std::sin(angle));
    // OpenCV camera axes in the world: z forward, x right (forward x up), y down.
    const Eigen::Vector3d z = (target - position).normalized();
    const Eigen::Vector3d x = z.cross(up).normalized();
    const Eigen::Vector3d y = z.cross(x);
    Eigen::Matrix3d R;  // cam_from_world: rows are the camera axes in the world
    R.row(0) = x.transpose();
    R.row(1) = y.transpose();
    R.row(2) = z.transpose();
    Camera c;
    char name[32];
    std::snprintf(name, sizeof(name), "%02d", i + 1);
    c.name = config.name_prefix + name;
    c.width = config.width;
    c.height = config.height;
    c.fx = c.fy = config.focal_px;
    c.cx = (config.width - 1) / 2.0;
    c.cy = (config.height - 1) / 2.0;
    c.distortion = config.distortion;
    c.num_distortion = 5;
    SetRotation(R, &c);
    c.translation_m = -(c.Rotation() * position);
    rig.cameras.push_back(c);
  }
  return rig;
}

void SynthNoiseConfig::Check() const {
  if (!(noise_scale > 0.0) || !std::isfinite(noise_scale))
    throw InputError(kSource, "noise_scale: must be a finite number > 0");
  if (!(error_height_frac > 0.0) || !std::isfinite(error_height_frac))
    throw InputError(kSource, "error_height_frac: must be a finite number > 0");
  if (!(drift_time_s > 0.0) || !std::isfinite(drift_time_s))
    throw InputError(kSource, "drift_time_s: must be a finite number > 0 (seconds)");
  CheckProbability(drift_share, "drift_share");
  const SynthKeypointFactors& f = keypoint_factors;
  for (const auto& [value, name] : {std::pair{f.face, "face"},
                                    {f.shoulder, "shoulder"},
                                    {f.elbow, "elbow"},
                                    {f.wrist, "wrist"},
                                    {f.hip, "hip"},
                                    {f.knee, "knee"},
                                    {f.ankle, "ankle"},
                                    {f.foot, "foot"}})
    CheckNonNegative(value, std::string("keypoint_factors.") + name);
  CheckNonNegative(offset_front_frac, "offset_front_frac");
  CheckNonNegative(offset_back_frac, "offset_back_frac");
  CheckProbability(gross_rate, "gross_rate");
  if (gross_max_frames < 1) throw InputError(kSource, "gross_max_frames: must be at least 1");
  CheckNonNegative(gross_min_frac, "gross_min_frac");
  CheckNonNegative(gross_max_frac, "gross_max_frac");
  if (gross_max_frac < gross_min_frac)
    throw InputError(kSource, "gross_max_frac: must not be below gross_min_frac");
  CheckProbability(occluded_drop_prob, "occluded_drop_prob");
  CheckNonNegative(occluded_error_factor, "occluded_error_factor");
  CheckProbability(occluded_confidence_factor, "occluded_confidence_factor");
  CheckNonNegative(torso_radius_m, "torso_radius_m");
  CheckNonNegative(limb_radius_m, "limb_radius_m");
  CheckProbability(confidence_mean, "confidence_mean");
  CheckNonNegative(confidence_spread, "confidence_spread");
  CheckNonNegative(confidence_error_slope, "confidence_error_slope");
  CheckNonNegative(pixel_sigma_px, "pixel_sigma_px");
  CheckNonNegative(sigma_spread, "sigma_spread");
  if (!(confidence_sigma_px >= 0.0))
    throw InputError(kSource, "confidence_sigma_px: must not be negative");
  CheckProbability(dropout_prob, "dropout_prob");
  CheckProbability(swap_prob, "swap_prob");
  CheckProbability(spike_rate, "spike_rate");
  CheckProbability(frame_drop_prob, "frame_drop_prob");
  if (swap_max_frames < 1) throw InputError(kSource, "swap_max_frames: must be at least 1");
  CheckNonNegative(spike_duration_sigma_frames, "spike_duration_sigma_frames");
  if (max_spikes < 0) throw InputError(kSource, "max_spikes: must not be negative");
  if (max_spike_views < 1) throw InputError(kSource, "max_spike_views: must be at least 1");
  CheckNonNegative(latency_ms, "latency_ms");
  CheckNonNegative(jitter_ms, "jitter_ms");
  CheckNonNegative(distractor_offset_m, "distractor_offset_m");
}

void SynthPeopleConfig::Check() const {
  for (size_t i = 0; i < body_scales.size(); ++i) {
    const double b = body_scales[i];
    if (!(b >= 0.3 && b <= 3.0))
      throw InputError(kSource, "people.body_scales[" + std::to_string(i) +
                                    "]: " + std::to_string(b) + " is not in [0.3, 3]");
  }
  if (!(spacing_m > 0.0) || !std::isfinite(spacing_m))
    throw InputError(kSource, "people.spacing_m: must be a finite number > 0 (metres)");
  CheckNonNegative(min_separation_m, "people.min_separation_m");
  CheckProbability(ghost_rate, "people.ghost_rate");
}

SynthNoiseConfig SynthNoiseConfig::None() {
  SynthNoiseConfig n;
  n.pixel_sigma_px = 0.0;
  n.sigma_spread = 0.0;
  n.dropout_prob = 0.0;
  n.swap_prob = 0.0;
  n.spike_rate = 0.0;
  n.frame_drop_prob = 0.0;
  n.latency_ms = 0.0;
  n.jitter_ms = 0.0;
  return n;
}

SynthNoiseConfig SynthNoiseConfig::Realistic() {
  SynthNoiseConfig n;
  n.detector = SynthDetector::kRealistic;
  // A detector that reports every keypoint (BlazePose does, with a visibility): few dropouts,
  // and swaps as rare as the take's gross errors allow.
  n.dropout_prob = kRealisticDropoutProb;
  n.swap_prob = kRealisticSwapProb;
  return n;
}

SynthMotion LoadSynthMotion(const std::string& bvh_path, const std::string& keypoint_map_path) {
  SynthMotion m;
  m.bvh = ReadBvhClip(bvh_path);
  m.map = LoadKeypointMap(keypoint_map_path, m.bvh.skeleton);
  return m;
}

namespace {

std::vector<SynthMotion> OneMotion(SynthMotion m) {
  std::vector<SynthMotion> v;
  v.push_back(std::move(m));
  return v;
}

}  // namespace

SyntheticRig::SyntheticRig(SynthMotion subject, std::optional<SynthMotion> distractor,
                           const SyntheticRigConfig& config)
    : SyntheticRig(OneMotion(std::move(subject)), std::move(distractor), config) {}

SyntheticRig::SyntheticRig(std::vector<SynthMotion> performers,
                           std::optional<SynthMotion> distractor, const SyntheticRigConfig& config)
    : distractor_(std::move(distractor)), config_(config) {
  config_.ring.Check();
  config_.noise.Check();
  config_.people.Check();
  if (performers.empty()) throw InputError(kSource, "no performers");
  performers_.resize(performers.size());
  for (size_t i = 0; i < performers.size(); ++i) {
    if (performers[i].bvh.motion.num_frames < 1) {
      throw InputError(kSource, i == 0
                                    ? std::string("the subject's clip has no frames")
                                    : "performer " + std::to_string(i) + "'s clip has no frames");
    }
    MOCAP_CHECK(performers[i].map.layout && performers[i].map.layout->size() <= 32);
    if (performers[i].map.layout != performers[0].map.layout) {
      throw InputError(kSource, "performer " + std::to_string(i) + "'s keypoint map is " +
                                    performers[i].map.layout->name + ", the subject's " +
                                    performers[0].map.layout->name);
    }
    performers_[i].motion = std::move(performers[i]);
  }
  const SynthMotion& subject = performers_[0].motion;
  if (distractor_) {
    if (distractor_->bvh.motion.num_frames < 1)
      throw InputError(kSource, "the distractor's clip has no frames");
    if (distractor_->map.layout != subject.map.layout) {
      throw InputError(kSource, "the distractor's keypoint map is " +
                                    distractor_->map.layout->name + ", the subject's " +
                                    subject.map.layout->name);
    }
  }
  frame_period_ns_ = static_cast<int64_t>(std::llround(subject.bvh.motion.frame_time_s * 1e9));
  if (config_.cameras) {
    config_.ring.centre_m = RigVolumeCentre(*config_.cameras);
    config_.ring.num_cameras = config_.cameras->size();
  }
  multi_ = performers_.size() > 1 || config_.people.ghost_rate > 0.0;

  // Body scale, then the root path's statistics.
  for (size_t i = 0; i < performers_.size(); ++i) {
    Performer& p = performers_[i];
    p.scale = config_.people.body_scale(static_cast<int>(i));
    if (p.scale != 1.0) ScaleMotion(p.scale, &p.motion);
    p.path_m = RootPath(p.motion);
    p.mean_m = MeanHorizontal(p.path_m);
    for (const Eigen::Vector3d& q : p.path_m) {
      const Eigen::Vector2d d(q.x() - p.mean_m.x(), q.z() - p.mean_m.z());
      p.range_m = std::max(p.range_m, d.norm());
      p.scatter += d * d.transpose();
    }
  }
  SetUpRealistic();  // the capsules (cameras come below)
  PlacePerformers();
  subject_shift_m_ = performers_[0].shift_m;

  // The ring fits every performer's path.
  const Eigen::Vector3d centre(config_.ring.centre_m.x(), 0.0, config_.ring.centre_m.z());
  double reach_m = 0.0;
  for (const Performer& p : performers_)
    reach_m = std::max(reach_m, (p.place_m - centre).norm() + p.range_m);
  if (config_.cameras) {
    rig_ = *config_.cameras;
    radius_m_ = 0.0;
    for (const Camera& c : rig_.cameras) {
      const Eigen::Vector3d d = c.Centre() - centre;
      radius_m_ += std::hypot(d.x(), d.z()) / rig_.size();
    }
    radius_m_ = std::max(radius_m_, 1.0);
  } else {
    radius_m_ = config_.ring.radius_m > 0.0 ? config_.ring.radius_m : std::max(4.0, reach_m + 3.0);
    RingRigConfig ring = config_.ring;
    ring.radius_m = radius_m_;
    rig_ = MakeRingRig(ring);
  }
  camera_centres_.clear();
  for (const Camera& c : rig_.cameras) camera_centres_.push_back(c.Centre());

  if (distractor_) {
    // Beside the subject, perpendicular to its main direction of travel, and moving with it:
    // each frame the distractor's root is put at the subject's root plus the side offset.
    const Performer& p0 = performers_[0];
    Eigen::Vector2d side(1.0, 0.0);
    if (p0.range_m > 0.25) {
      const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es(p0.scatter);
      const Eigen::Vector2d travel = es.eigenvectors().col(1);
      side = Eigen::Vector2d(-travel.y(), travel.x());
    }
    distractor_offset_m_ =
        config_.noise.distractor_offset_m * Eigen::Vector3d(side.x(), 0.0, side.y());
    distractor_root_m_ = RootPath(*distractor_);
    Precompute(*distractor_, Eigen::Vector3d::Zero(), &distractor_kp_);
  }
  limbs_ = Limbs(layout());

  const int N = num_performers();
  streams_.resize(rig_.size());
  const int K = layout().size();
  for (int c = 0; c < rig_.size(); ++c) {
    CameraStreams& st = streams_[c];
    st.main.noise.seed(StreamSeed(config_.seed, c, 0));
    st.main.dropout.seed(StreamSeed(config_.seed, c, 1));
    st.swap.seed(StreamSeed(config_.seed, c, 2));
    st.drop.seed(StreamSeed(config_.seed, c, 3));
    st.jitter.seed(StreamSeed(config_.seed, c, 4));
    st.main.realistic.seed(StreamSeed(config_.seed, c, 6));
    std::mt19937_64 direction(StreamSeed(config_.seed, c, 7));
    const double angle = 2.0 * kPi * Uniform(direction);
    st.offset_direction = Eigen::Vector2d(std::cos(angle), std::sin(angle));
    st.main.Reset(2 * K);
    st.ghost.seed(StreamSeed(config_.seed, c, 8));
    st.shuffle.seed(StreamSeed(config_.seed, c, 9));
    st.performers.resize(N - 1);
    st.performer_swap.resize(N - 1);
    st.performer_swap_left.assign(N - 1, 0);
    for (int p = 1; p < N; ++p) {
      NoiseState& ns = st.performers[p - 1];
      ns.noise.seed(StreamSeed(config_.seed, c, 16 * p + 0));
      ns.dropout.seed(StreamSeed(config_.seed, c, 16 * p + 1));
      ns.realistic.seed(StreamSeed(config_.seed, c, 16 * p + 6));
      st.performer_swap[p - 1].seed(StreamSeed(config_.seed, c, 16 * p + 2));
      ns.Reset(K);
    }
  }
  spike_rng_.seed(StreamSeed(config_.seed, -1, 5));
  performer_frame_.assign(N, 0);
  performer_px_.resize(N);
  performer_depth_.resize(N);
  bound_centre_m_.assign(N, Eigen::Vector3d::Zero());
  bound_radius_m_.assign(N, 0.0);
}

namespace {

// Clip frame of a performer at rig frame i (performer 0: i modulo its clip).
int PerformerFrame(int64_t i, double rig_frame_time_s, const Motion& m, int start_frame,
                   bool first) {
  if (first) return static_cast<int>(i % m.num_frames);
  const int64_t f = std::llround(i * rig_frame_time_s / m.frame_time_s) + start_frame;
  return static_cast<int>(f % m.num_frames);
}

}  // namespace

void SyntheticRig::PlacePerformer(Performer* p, double yaw_deg,
                                  const Eigen::Vector3d& shift_m) const {
  SynthMotion& m = p->motion;
  const JointChannels root = m.bvh.skeleton.channels(0);
  const int num_channels = m.bvh.skeleton.num_channels();
  const Eigen::Vector3d shift_units = shift_m / m.map.skeleton_unit_m;
  const bool turned = yaw_deg != 0.0;
  const Eigen::Matrix3d turn = AxisRotation(1, yaw_deg);
  p->yaw_deg = yaw_deg;
  p->shift_m = shift_m;
  // Placed ground-truth channels: the turn and the shift go into the root's channels (file
  // units).
  p->channels.resize(m.bvh.motion.num_frames);
  Eigen::Vector3d previous_deg = Eigen::Vector3d::Zero();
  for (int f = 0; f < m.bvh.motion.num_frames; ++f) {
    const double* src = m.bvh.motion.frame(f);
    std::vector<double>& ch = p->channels[f];
    ch.assign(src, src + num_channels);
    if (!root.has_position()) continue;
    if (!turned) {
      for (int a = 0; a < 3; ++a) ch[root.position[a]] += shift_units[a];
      continue;
    }
    // x_in_world = turn * x_in_clip + shift: root rotation turn * R, position turn * t + shift.
    Eigen::Vector3d t(ch[root.position[0]], ch[root.position[1]], ch[root.position[2]]);
    t = turn * t + shift_units;
    for (int a = 0; a < 3; ++a) ch[root.position[a]] = t[a];
    const Eigen::Vector3d angles(ch[root.rotation[0]], ch[root.rotation[1]], ch[root.rotation[2]]);
    const Eigen::Vector3d placed =
        EulerFromMatrixNear(turn * MatrixFromEuler(angles, root.rotation_order),
                            root.rotation_order, f == 0 ? angles : previous_deg);
    for (int a = 0; a < 3; ++a) ch[root.rotation[a]] = placed[a];
    previous_deg = placed;
  }
  if (!root.has_position()) {
    // Shift through the root's offset instead (the skeleton then differs from the file's);
    // such a performer is never turned.
    MOCAP_CHECK(!turned);
    RawSkeleton raw = m.bvh.skeleton.ToRaw();
    raw.root.offset += shift_units;
    m.bvh.skeleton = Skeleton::Build(raw);
  }
  Precompute(m, Eigen::Vector3d::Zero(), &p->keypoints);
  if (root.has_position()) {
    for (auto& frame : p->keypoints) {
      for (Eigen::Vector3d& k : frame)
        k = turned ? Eigen::Vector3d(turn * k + shift_m) : k + shift_m;
    }
  }
  p->root_m = p->path_m;
  for (Eigen::Vector3d& r : p->root_m)
    r = turned ? Eigen::Vector3d(turn * r + shift_m) : r + shift_m;
}

void SyntheticRig::PlacePerformers() {
  const SynthPeopleConfig& pc = config_.people;
  const int N = num_performers();
  const Eigen::Vector3d centre(config_.ring.centre_m.x(), 0.0, config_.ring.centre_m.z());
  Performer& first = performers_[0];
  if (N == 1) {
    first.place_m = centre;
    PlacePerformer(&first, 0.0, centre - first.mean_m);
    return;
  }
  // Turns: every second travelling performer walks across the previous one's direction.
  std::vector<double> yaw_deg(N, 0.0);
  int travelling = 0;
  Eigen::Vector2d previous = Eigen::Vector2d::UnitX();  // placed travel direction (x, z)
  for (int i = 0; i < N; ++i) {
    const Performer& p = performers_[i];
    if (p.range_m <= 0.25) continue;
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es(p.scatter);
    const Eigen::Vector2d own = es.eigenvectors().col(1);
    const JointChannels& root = p.motion.bvh.skeleton.channels(0);
    if (pc.crossing && travelling % 2 == 1 && i > 0 && root.has_position() && root.has_rotation()) {
      const Eigen::Vector2d across(-previous.y(), previous.x());
      yaw_deg[i] = WrapDeg(HeadingDeg(across) - HeadingDeg(own));
    }
    const Eigen::Vector3d placed =
        AxisRotation(1, yaw_deg[i]) * Eigen::Vector3d(own.x(), 0, own.y());
    previous = Eigen::Vector2d(placed.x(), placed.z()).normalized();
    ++travelling;
  }
  const double step = 2.0 * kPi / N;
  const double ring_m = pc.spacing_m / (2.0 * std::sin(kPi / N));
  const double first_rad = config_.ring.first_angle_deg * kPi / 180.0;
  auto place_at = [&](int i, double radius_m, double angle_shift) {
    const double a = first_rad + i * step + angle_shift;
    return Eigen::Vector3d(centre.x() + radius_m * std::cos(a), 0.0,
                           centre.z() + radius_m * std::sin(a));
  };
  first.place_m = place_at(0, ring_m, 0.0);
  PlacePerformer(&first, 0.0, first.place_m - first.mean_m);

  // The separation check's frames: the clips' common period (performer 0's clip when the rig
  // stops there).
  const double frame_time_s = first.motion.bvh.motion.frame_time_s;
  int64_t horizon = first.motion.bvh.motion.num_frames;
  if (config_.loop) {
    for (const Performer& p : performers_)
      horizon = Lcm(horizon, p.motion.bvh.motion.num_frames, kSynthSeparationCheckFrames);
  }
  const double min_sq = pc.min_separation_m * pc.min_separation_m;
  for (int i = 1; i < N; ++i) {
    Performer& p = performers_[i];
    const Motion& motion = p.motion.bvh.motion;
    const Eigen::Matrix3d turn = AxisRotation(1, yaw_deg[i]);
    const Eigen::Vector3d turned_mean = turn * p.mean_m;
    bool found = false;
    for (double factor : {1.0, 1.5, 2.0, 3.0}) {
      for (double angle_shift : {0.0, step / 3.0, -step / 3.0}) {
        for (int k = 0; k < 8 && !found; ++k) {
          const int start =
              static_cast<int>(static_cast<int64_t>(motion.num_frames) * ((3 * i + k) % 8) / 8);
          const Eigen::Vector3d place = place_at(i, ring_m * factor, angle_shift);
          const Eigen::Vector3d shift = place - turned_mean;
          bool apart = true;
          for (int64_t t = 0; t < horizon && apart; ++t) {
            const Eigen::Vector3d r =
                turn * p.path_m[PerformerFrame(t, frame_time_s, motion, start, false)] + shift;
            for (int j = 0; j < i && apart; ++j) {
              const Performer& q = performers_[j];
              const Eigen::Vector3d& o = q.root_m[PerformerFrame(
                  t, frame_time_s, q.motion.bvh.motion, q.start_frame, j == 0)];
              const double dx = r.x() - o.x(), dz = r.z() - o.z();
              apart = dx * dx + dz * dz >= min_sq;
            }
          }
          if (!apart) continue;
          found = true;
          p.place_m = place;
          p.start_frame = start;
          PlacePerformer(&p, yaw_deg[i], shift);
        }
        if (found) break;
      }
      if (found) break;
    }
    if (!found) {
      throw InputError(kSource,
                       "people.min_separation_m: no place and start frame keeps performer " +
                           std::to_string(i) + " " + std::to_string(pc.min_separation_m) +
                           " m from the others; raise people.spacing_m or lower "
                           "people.min_separation_m");
    }
  }
}

int SyntheticRig::num_performers() const { return static_cast<int>(performers_.size()); }
const SynthMotion& SyntheticRig::performer(int i) const {
  MOCAP_CHECK(i >= 0 && i < num_performers());
  return performers_[i].motion;
}
double SyntheticRig::body_scale(int i) const {
  MOCAP_CHECK(i >= 0 && i < num_performers());
  return performers_[i].scale;
}
Eigen::Vector3d SyntheticRig::performer_place_m(int i) const {
  MOCAP_CHECK(i >= 0 && i < num_performers());
  return performers_[i].place_m;
}
double SyntheticRig::performer_yaw_deg(int i) const {
  MOCAP_CHECK(i >= 0 && i < num_performers());
  return performers_[i].yaw_deg;
}
int SyntheticRig::performer_start_frame(int i) const {
  MOCAP_CHECK(i >= 0 && i < num_performers());
  return performers_[i].start_frame;
}

void SyntheticRig::SetUpRealistic() {
  const KeypointLayout& l = layout();
  const SynthNoiseConfig& nc = config_.noise;
  keypoint_factor_.resize(l.size());
  for (int k = 0; k < l.size(); ++k)
    keypoint_factor_[k] = KeypointFactor(l.keypoints[k], nc.keypoint_factors);
  auto find = [&](const char* name) {
    const auto it = std::find(l.keypoints.begin(), l.keypoints.end(), name);
    return it == l.keypoints.end() ? -1 : static_cast<int>(it - l.keypoints.begin());
  };
  left_hip_ = find("left_hip");
  right_hip_ = find("right_hip");
  left_shoulder_ = find("left_shoulder");
  right_shoulder_ = find("right_shoulder");
  // Bones between keypoints (both ends present): limbs, torso sides and centre, head.
  auto add = [&](int a1, int a2, int b1, int b2, double radius_m) {
    if (a1 < 0 || a2 < 0 || b1 < 0 || b2 < 0) return;
    capsules_.push_back({a1, a2, b1, b2, radius_m});
  };
  auto bone = [&](const char* a, const char* b, double radius_m) {
    add(find(a), find(a), find(b), find(b), radius_m);
  };
  for (const char* side : {"left_", "right_"}) {
    const std::string s(side);
    bone((s + "shoulder").c_str(), (s + "elbow").c_str(), nc.limb_radius_m);
    bone((s + "elbow").c_str(), (s + "wrist").c_str(), nc.limb_radius_m);
    bone((s + "hip").c_str(), (s + "knee").c_str(), nc.limb_radius_m * 1.4);
    bone((s + "knee").c_str(), (s + "ankle").c_str(), nc.limb_radius_m);
    bone((s + "shoulder").c_str(), (s + "hip").c_str(), nc.torso_radius_m * 0.6);
  }
  add(left_shoulder_, right_shoulder_, left_hip_, right_hip_, nc.torso_radius_m);
  bone("neck", "head", nc.torso_radius_m * 0.75);
}

SyntheticRig::~SyntheticRig() = default;

SyntheticRig SyntheticRig::Default(const std::string& data_dir, const SyntheticRigConfig& config) {
  const std::string clip = data_dir + "/" + kDefaultSynthClip;
  const std::string map = data_dir + "/" + kDefaultSynthKeypointMap;
  return SyntheticRig(LoadSynthMotion(clip, map), LoadSynthMotion(clip, map), config);
}

void SyntheticRig::Precompute(const SynthMotion& motion, const Eigen::Vector3d& shift_m,
                              std::vector<std::vector<Eigen::Vector3d>>* keypoints) const {
  WorldPose world;
  keypoints->resize(motion.bvh.motion.num_frames);
  for (int f = 0; f < motion.bvh.motion.num_frames; ++f) {
    ForwardKinematics(motion.bvh.skeleton, motion.bvh.motion.frame(f), &world);
    KeypointsFromPose(motion.map, world, &(*keypoints)[f]);
    for (Eigen::Vector3d& k : (*keypoints)[f]) k += shift_m;
  }
}

void SyntheticRig::StepSpikes() {
  for (Spike& s : spikes_) --s.frames_left;
  spikes_.erase(std::remove_if(spikes_.begin(), spikes_.end(),
                               [](const Spike& s) { return s.frames_left <= 0; }),
                spikes_.end());
  // Always the same draws per frame, whether a spike starts or not.
  const double start = Uniform(spike_rng_);
  const double duration = std::abs(Normal(spike_rng_)) * config_.noise.spike_duration_sigma_frames;
  const double limb = Uniform(spike_rng_);
  const double num_views = Uniform(spike_rng_);
  uint64_t view_draws[4];
  for (uint64_t& v : view_draws) v = spike_rng_();
  if ((!distractor_ && num_performers() < 2) || limbs_.empty() ||
      static_cast<int>(spikes_.size()) >= config_.noise.max_spikes ||
      start >= config_.noise.spike_rate) {
    return;
  }
  Spike s;
  s.frames_left = std::max(1, static_cast<int>(std::lround(duration)));
  s.limb = std::min(static_cast<int>(limb * limbs_.size()), static_cast<int>(limbs_.size()) - 1);
  const int n = rig_.size();
  const int views =
      1 + std::min(static_cast<int>(num_views * std::min(config_.noise.max_spike_views, n)),
                   std::min(config_.noise.max_spike_views, n) - 1);
  for (int j = 0; j < views; ++j) {
    int c = static_cast<int>((view_draws[j % 4] + static_cast<uint64_t>(j / 4)) % n);
    while (s.views & (1u << c)) c = (c + 1) % n;  // distinct cameras
    s.views |= 1u << c;
  }
  spikes_.push_back(s);
}

const std::vector<Eigen::Vector3d>* SyntheticRig::BeginFrame(int64_t i, int f, SynthFrame* out) {
  const int K = layout().size();
  const int C = rig_.size();
  const int N = num_performers();
  const double frame_time_s = subject().bvh.motion.frame_time_s;
  out->frame_number = i;
  out->capture_time_ns =
      config_.start_time_ns + static_cast<int64_t>(std::llround(i * frame_time_s * 1e9));
  out->clip_frame = f;
  out->channels = performers_[0].channels[f];
  out->keypoints_m = performers_[0].keypoints[f];
  out->views.resize(C);
  out->delivered.assign(C, 1);
  out->corruption.assign(static_cast<size_t>(C) * K, 0);
  out->people.resize(N);
  out->detection_person.resize(C);
  performer_frame_[0] = f;
  for (int p = 1; p < N; ++p) {
    const Performer& q = performers_[p];
    performer_frame_[p] =
        PerformerFrame(i, frame_time_s, q.motion.bvh.motion, q.start_frame, false);
  }
  for (int p = 0; p < N; ++p) {
    out->people[p].channels = performers_[p].channels[performer_frame_[p]];
    out->people[p].keypoints_m = performers_[p].keypoints[performer_frame_[p]];
    out->people[p].views_seen = 0;
  }

  StepSpikes();
  out->active_spikes = static_cast<int>(spikes_.size());
  if (!distractor_) {
    if (N < 2) return nullptr;
    // Spikes take a limb from the performer nearest to performer 0.
    const Eigen::Vector3d& r0 = performers_[0].root_m[f];
    int nearest = 1;
    double best = std::numeric_limits<double>::infinity();
    for (int p = 1; p < N; ++p) {
      const Eigen::Vector3d& r = performers_[p].root_m[performer_frame_[p]];
      const double d = std::hypot(r.x() - r0.x(), r.z() - r0.z());
      if (d < best) best = d, nearest = p;
    }
    return &performers_[nearest].keypoints[performer_frame_[nearest]];
  }
  const double t = i * frame_time_s;
  const int dn = distractor_->bvh.motion.num_frames;
  // Half a clip ahead, so the same clip as distractor shows a different pose.
  const size_t df =
      static_cast<size_t>((std::llround(t / distractor_->bvh.motion.frame_time_s) + dn / 2) % dn);
  Eigen::Vector3d shift = performers_[0].root_m[f] - distractor_root_m_[df];
  shift.y() = 0.0;
  shift += distractor_offset_m_;
  distractor_points_.resize(K);
  for (int k = 0; k < K; ++k) distractor_points_[k] = distractor_kp_[df][k] + shift;
  return &distractor_points_;
}

bool SyntheticRig::StepView(int c, const SynthFrame& frame, CameraFrame2D* view,
                            uint8_t* delivered) {
  const SynthNoiseConfig& nc = config_.noise;
  CameraStreams& st = streams_[c];
  view->camera = c;
  view->frame_number = frame.frame_number;
  view->capture_time_ns = frame.capture_time_ns;
  // Frame drop and arrival: one draw each per frame.
  *delivered = Uniform(st.drop) >= nc.frame_drop_prob;
  const double jitter = Normal(st.jitter);
  const double arrival_ms = std::max(0.0, nc.latency_ms + nc.jitter_ms * jitter);
  view->arrival_time_ns =
      frame.capture_time_ns + static_cast<int64_t>(std::llround(arrival_ms * 1e6));
  // Swap state: two draws per frame.
  const double swap_start = Uniform(st.swap);
  const double swap_length = Uniform(st.swap);
  if (st.swap_left == 0 && swap_start < nc.swap_prob) {
    st.swap_left =
        1 + std::min(static_cast<int>(swap_length * nc.swap_max_frames), nc.swap_max_frames - 1);
  }
  const bool swapped = st.swap_left > 0;
  if (swapped) --st.swap_left;
  return swapped;
}

void SyntheticRig::WhiteKeypoints(int c, int slot, NoiseState& ns,
                                  const std::vector<Eigen::Vector2d>& px,
                                  const std::vector<double>& depth, SynthFrame* out) {
  const SynthNoiseConfig& nc = config_.noise;
  const Camera& cam = rig_.cameras[c];
  const double confidence_sigma = nc.confidence_sigma();
  const int K = layout().size();
  Span<Keypoint2D> kp = out->views[c].person(slot);
  for (int k = 0; k < K; ++k) {
    // Fixed draws per keypoint: two for the noise, one for its spread, one for dropout.
    const double n1 = Normal(ns.noise), n2 = Normal(ns.noise), spread = Normal(ns.noise);
    const double u_drop = Uniform(ns.dropout);
    uint8_t& flags = out->corruption[static_cast<size_t>(c) * K + k];
    const double sigma = nc.noise_scale * nc.pixel_sigma_px * std::max(depth[k], 0.0) / radius_m_ *
                         std::exp(nc.sigma_spread * spread);
    const double x = px[k].x() + sigma * n1;
    const double y = px[k].y() + sigma * n2;
    if (!std::isfinite(x) || !std::isfinite(y) || !(depth[k] > 0.0) || !cam.InImage(x, y)) {
      kp[k] = Keypoint2D{};
      if (slot == 0) flags |= kSynthOutOfImage;
      continue;
    }
    if (u_drop < nc.dropout_prob) {
      kp[k] = Keypoint2D{};
      if (slot == 0) flags |= kSynthDropout;
      continue;
    }
    const double confidence =
        std::max(0.01, std::exp(-sigma * sigma / (2.0 * confidence_sigma * confidence_sigma)));
    kp[k] =
        Keypoint2D{static_cast<float>(x), static_cast<float>(y), static_cast<float>(confidence)};
  }
}

double SyntheticRig::ImageHeightPx(const std::vector<Eigen::Vector2d>& px,
                                   const std::vector<double>& depth) const {
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  for (size_t k = 0; k < px.size(); ++k) {
    if (!(depth[k] > 0.0) || !std::isfinite(px[k].y())) continue;
    lo = std::min(lo, px[k].y());
    hi = std::max(hi, px[k].y());
  }
  return hi > lo ? std::max(hi - lo, 1.0) : 1.0;
}

bool SyntheticRig::Occluded(int c, const std::vector<Eigen::Vector3d>& points, int k) const {
  const Eigen::Vector3d& origin = camera_centres_[c];
  const Eigen::Vector3d& p = points[k];
  if (!p.allFinite()) return false;
  const double length = (p - origin).norm();
  for (const Capsule& b : capsules_) {
    if (k == b.a1 || k == b.a2 || k == b.b1 || k == b.b2) continue;
    const Eigen::Vector3d a = 0.5 * (points[b.a1] + points[b.a2]);
    const Eigen::Vector3d e = 0.5 * (points[b.b1] + points[b.b2]);
    if (!a.allFinite() || !e.allFinite()) continue;
    double s = 0, t = 0;
    ClosestOnSegments(origin, p, a, e, &s, &t);
    const double distance = ((origin + s * (p - origin)) - (a + t * (e - a))).norm();
    // The ray comes within the capsule's radius of its axis, well before the keypoint: the
    // capsule's surface is in front of it.
    if (distance < b.radius_m && (1.0 - s) * length > 0.75 * b.radius_m) return true;
  }
  return false;
}

bool SyntheticRig::OccludedByOthers(int c, int self, const Eigen::Vector3d& p) const {
  if (!p.allFinite()) return false;
  const Eigen::Vector3d& origin = camera_centres_[c];
  const Eigen::Vector3d ray = p - origin;
  const double length = ray.norm();
  if (!(length > 0.0)) return false;
  for (int q = 0; q < num_performers(); ++q) {
    if (q == self || !(bound_radius_m_[q] > 0.0)) continue;
    // Cheap cull: the ray misses the other performer's bounding sphere.
    const double along =
        std::clamp((bound_centre_m_[q] - origin).dot(ray) / (length * length), 0.0, 1.0);
    if ((origin + along * ray - bound_centre_m_[q]).norm() > bound_radius_m_[q]) continue;
    const std::vector<Eigen::Vector3d>& points = performers_[q].keypoints[performer_frame_[q]];
    for (const Capsule& b : capsules_) {
      const Eigen::Vector3d a = 0.5 * (points[b.a1] + points[b.a2]);
      const Eigen::Vector3d e = 0.5 * (points[b.b1] + points[b.b2]);
      if (!a.allFinite() || !e.allFinite()) continue;
      double s = 0, t = 0;
      ClosestOnSegments(origin, p, a, e, &s, &t);
      const double distance = ((origin + s * ray) - (a + t * (e - a))).norm();
      if (distance < b.radius_m && (1.0 - s) * length > 0.75 * b.radius_m) return true;
    }
  }
  return false;
}

double SyntheticRig::OffsetPx(int c, const std::vector<Eigen::Vector3d>& points,
                              double height_px) const {
  const SynthNoiseConfig& nc = config_.noise;
  const double front = nc.offset_front_frac, back = nc.offset_back_frac;
  double cos_view = 1.0;
  if (left_hip_ >= 0 && right_hip_ >= 0 && left_shoulder_ >= 0 && right_shoulder_ >= 0) {
    // Facing direction: (left - right) x up (Y up, right-handed).
    const Eigen::Vector3d across =
        points[left_hip_] - points[right_hip_] + points[left_shoulder_] - points[right_shoulder_];
    Eigen::Vector3d forward = across.cross(Eigen::Vector3d::UnitY());
    forward.y() = 0.0;
    const Eigen::Vector3d mid = 0.5 * (points[left_hip_] + points[right_hip_]);
    Eigen::Vector3d to_camera = camera_centres_[c] - mid;
    to_camera.y() = 0.0;
    if (forward.allFinite() && forward.norm() > 1e-9 && to_camera.norm() > 1e-9)
      cos_view = forward.normalized().dot(to_camera.normalized());
  }
  return nc.noise_scale * height_px * (front + (back - front) * (1.0 - cos_view) / 2.0);
}

void SyntheticRig::RealisticKeypoints(int c, int slot, NoiseState& ns, int state_person,
                                      const PersonView& pv, SynthFrame* out) {
  const SynthNoiseConfig& nc = config_.noise;
  const Camera& cam = rig_.cameras[c];
  const CameraStreams& st = streams_[c];
  const int K = layout().size();
  const bool others_hide = pv.performer >= 0 && num_performers() > 1 && config_.people.occlusion;
  const double rho = std::exp(-subject().bvh.motion.frame_time_s / nc.drift_time_s);
  const double innovation = std::sqrt(1.0 - rho * rho);
  const double drift_weight = std::sqrt(nc.drift_share);
  const double white_weight = std::sqrt(1.0 - nc.drift_share);
  const Eigen::Vector2d offset = pv.offset_px * st.offset_direction;
  Span<Keypoint2D> kp = out->views[c].person(slot);
  for (int k = 0; k < K; ++k) {
    // Fixed draws per keypoint: drift (2), white (2), gross error (4), confidence, occlusion;
    // and one for dropout.
    const double d1 = Normal(ns.realistic), d2 = Normal(ns.realistic);
    const double w1 = Normal(ns.realistic), w2 = Normal(ns.realistic);
    const double g_start = Uniform(ns.realistic), g_length = Uniform(ns.realistic);
    const double g_angle = Uniform(ns.realistic), g_size = Uniform(ns.realistic);
    const double n_confidence = Normal(ns.realistic), u_occluded = Uniform(ns.realistic);
    const double u_drop = Uniform(ns.dropout);
    const size_t state = static_cast<size_t>(state_person) * K + k;
    Eigen::Vector2d& drift = ns.drift[state];
    drift = st.drift_started ? Eigen::Vector2d(rho * drift + innovation * Eigen::Vector2d(d1, d2))
                             : Eigen::Vector2d(d1, d2);
    if (ns.gross_left[state] == 0 && g_start < nc.gross_rate) {
      ns.gross_left[state] =
          1 + std::min(static_cast<int>(g_length * nc.gross_max_frames), nc.gross_max_frames - 1);
      const double size = nc.noise_scale * pv.height_px *
                          (nc.gross_min_frac + (nc.gross_max_frac - nc.gross_min_frac) * g_size);
      ns.gross_px[state] =
          size * Eigen::Vector2d(std::cos(2.0 * kPi * g_angle), std::sin(2.0 * kPi * g_angle));
    }
    Eigen::Vector2d gross = Eigen::Vector2d::Zero();
    if (ns.gross_left[state] > 0) {
      gross = ns.gross_px[state];
      --ns.gross_left[state];
    }

    uint8_t& flags = out->corruption[static_cast<size_t>(c) * K + k];
    const bool occluded =
        Occluded(c, *pv.points, k) || (others_hide && !(pv.not_own & (1u << k)) &&
                                       OccludedByOthers(c, pv.performer, (*pv.points)[k]));
    if (slot == 0 && occluded) flags |= kSynthOccluded;
    uint8_t& episode = ns.occlusion[state];
    if (!occluded) {
      episode = 0;
    } else if (episode == 0) {
      episode = u_occluded < nc.occluded_drop_prob ? 2 : 1;
    }
    const double sigma = nc.noise_scale * nc.error_height_frac * pv.height_px * keypoint_factor_[k];
    Eigen::Vector2d error = sigma * (drift_weight * drift + white_weight * Eigen::Vector2d(w1, w2));
    if (occluded) error *= nc.occluded_error_factor;
    error += offset + gross;
    const double x = (*pv.px)[k].x() + error.x();
    const double y = (*pv.px)[k].y() + error.y();
    if (!std::isfinite(x) || !std::isfinite(y) || !((*pv.depth)[k] > 0.0) || !cam.InImage(x, y)) {
      kp[k] = Keypoint2D{};
      if (slot == 0) flags |= kSynthOutOfImage;
      continue;
    }
    if (u_drop < nc.dropout_prob || episode == 2) {
      kp[k] = Keypoint2D{};
      if (slot == 0 && u_drop < nc.dropout_prob) flags |= kSynthDropout;
      continue;
    }
    double confidence = nc.confidence_mean -
                        nc.confidence_error_slope * std::min(3.0, error.norm() / sigma) +
                        nc.confidence_spread * n_confidence;
    if (occluded) confidence *= nc.occluded_confidence_factor;
    kp[k] = Keypoint2D{static_cast<float>(x), static_cast<float>(y),
                       static_cast<float>(std::clamp(confidence, 0.02, 1.0))};
  }
}

void SyntheticRig::ApplySwap(int c, int slot, SynthFrame* out) const {
  const KeypointLayout& l = layout();
  const size_t base = static_cast<size_t>(c) * l.size();
  Span<Keypoint2D> kp = out->views[c].person(slot);
  for (const auto& [left, right] : l.left_right) {
    std::swap(kp[left], kp[right]);
    if (slot != 0) continue;
    std::swap(out->corruption[base + left], out->corruption[base + right]);
    out->corruption[base + left] |= kSynthSwapped;
    out->corruption[base + right] |= kSynthSwapped;
  }
}

bool SyntheticRig::Ghost(int c, int slot, SynthFrame* out) {
  constexpr int kMaxKeypoints = 32;
  const Camera& cam = rig_.cameras[c];
  CameraStreams& st = streams_[c];
  const int K = layout().size();
  // Fixed draws per frame: 7, and 4 per keypoint.
  const double u_start = Uniform(st.ghost), u_who = Uniform(st.ghost), u_time = Uniform(st.ghost);
  const double u_x = Uniform(st.ghost), u_y = Uniform(st.ghost), u_keep = Uniform(st.ghost);
  const double u_scale = Uniform(st.ghost);
  double draws[kMaxKeypoints][4];
  for (int k = 0; k < K; ++k) {
    draws[k][0] = Uniform(st.ghost);
    draws[k][1] = Normal(st.ghost);
    draws[k][2] = Normal(st.ghost);
    draws[k][3] = Uniform(st.ghost);
  }
  if (!(u_start < config_.people.ghost_rate)) return false;
  const int N = num_performers();
  const Performer& who = performers_[std::min(static_cast<int>(u_who * N), N - 1)];
  const int n = who.motion.bvh.motion.num_frames;
  const std::vector<Eigen::Vector3d>& points =
      who.keypoints[std::min(static_cast<int>(u_time * n), n - 1)];
  ghost_px_.resize(K);
  ghost_depth_.resize(K);
  ProjectPoints(cam, points, ghost_px_);
  const Eigen::Matrix3d R = cam.Rotation();
  Eigen::Vector2d lo(1e300, 1e300), hi(-1e300, -1e300);
  for (int k = 0; k < K; ++k) {
    ghost_depth_[k] = (R * points[k] + cam.translation_m).z();
    if (!(ghost_depth_[k] > 0.0) || !ghost_px_[k].allFinite()) continue;
    lo = lo.cwiseMin(ghost_px_[k]);
    hi = hi.cwiseMax(ghost_px_[k]);
  }
  if (!(hi.x() >= lo.x())) return false;  // all behind the camera
  const double scale = 0.7 + 0.6 * u_scale;
  const double height_px = std::max(1.0, scale * (hi.y() - lo.y()));
  const Eigen::Vector2d centre = 0.5 * (lo + hi);
  const Eigen::Vector2d target(cam.width * (0.15 + 0.7 * u_x), cam.height * (0.2 + 0.6 * u_y));
  const double keep_prob = 0.5 + 0.5 * u_keep;
  Span<Keypoint2D> kp = out->views[c].person(slot);
  for (int k = 0; k < K; ++k) {
    kp[k] = Keypoint2D{};
    if (!(ghost_depth_[k] > 0.0) || !ghost_px_[k].allFinite() || draws[k][0] >= keep_prob) continue;
    const Eigen::Vector2d q = target + scale * (ghost_px_[k] - centre) +
                              0.02 * height_px * Eigen::Vector2d(draws[k][1], draws[k][2]);
    if (!cam.InImage(q.x(), q.y())) continue;
    kp[k] = Keypoint2D{static_cast<float>(q.x()), static_cast<float>(q.y()),
                       static_cast<float>(0.15 + 0.4 * draws[k][3])};
  }
  return true;
}

void SyntheticRig::CompactAndShuffle(int c, SynthFrame* out) {
  CameraFrame2D& view = out->views[c];
  const int K = layout().size();
  const uint64_t seed = streams_[c].shuffle();  // one draw per frame
  kept_slots_.clear();
  for (int s = 0; s < view.num_people; ++s) {
    const Span<const Keypoint2D> kp = static_cast<const CameraFrame2D&>(view).person(s);
    bool any = false;
    for (int k = 0; k < K; ++k) any |= kp[k].detected();
    if (any) kept_slots_.push_back(s);
  }
  const int n = static_cast<int>(kept_slots_.size());
  if (config_.people.shuffle) {
    for (int i = n - 1; i > 0; --i) {  // Fisher-Yates
      const uint64_t r = SplitMix(seed + static_cast<uint64_t>(i) * 0x9E3779B97F4A7C15ull);
      std::swap(kept_slots_[i], kept_slots_[r % static_cast<uint64_t>(i + 1)]);
    }
  }
  shuffle_keypoints_.resize(static_cast<size_t>(n) * K);
  std::vector<int>& who = out->detection_person[c];
  who.resize(n);
  for (int i = 0; i < n; ++i) {
    const Span<const Keypoint2D> kp =
        static_cast<const CameraFrame2D&>(view).person(kept_slots_[i]);
    std::copy(kp.begin(), kp.end(), shuffle_keypoints_.begin() + static_cast<size_t>(i) * K);
    who[i] = slot_person_[kept_slots_[i]];
  }
  view.Resize(view.layout, n);
  std::copy(shuffle_keypoints_.begin(), shuffle_keypoints_.end(), view.keypoints.begin());
  std::fill(view.track_ids.begin(), view.track_ids.end(), 0);
}

bool SyntheticRig::Next(SynthFrame* out) {
  const int clip_n = clip_frames();
  if (!config_.loop && next_frame_ >= clip_n) return false;
  const int64_t i = next_frame_++;
  const int f = static_cast<int>(i % clip_n);
  const SynthNoiseConfig& nc = config_.noise;
  const bool realistic = nc.detector == SynthDetector::kRealistic;
  const KeypointLayout& l = layout();
  const int K = l.size();
  const int N = num_performers();
  const std::vector<Eigen::Vector3d>* spike_source = BeginFrame(i, f, out);
  const bool distractor_shown = distractor_ && nc.distractor_visible;
  // Slots: performers, the visible distractor, a ghost (multi-person); subject and
  // distractor otherwise.
  const int distractor_slot = multi_ ? N : 1;
  const int slots = multi_ ? N + (distractor_shown ? 1 : 0) + 1 : (distractor_shown ? 2 : 1);
  const std::vector<Eigen::Vector3d>& subject_points = performers_[0].keypoints[f];
  if (multi_) {
    slot_person_.assign(slots, -1);
    for (int p = 0; p < N; ++p) slot_person_[p] = p;
    // Bounding spheres of the performers for the inter-person occlusion test.
    double capsule_m = 0.0;
    for (const Capsule& b : capsules_) capsule_m = std::max(capsule_m, b.radius_m);
    for (int p = 0; p < N; ++p) {
      const std::vector<Eigen::Vector3d>& points = performers_[p].keypoints[performer_frame_[p]];
      Eigen::Vector3d centre = Eigen::Vector3d::Zero();
      int n = 0;
      for (const Eigen::Vector3d& q : points) {
        if (q.allFinite()) centre += q, ++n;
      }
      bound_radius_m_[p] = 0.0;
      if (n == 0) continue;
      centre /= n;
      double r = 0.0;
      for (const Eigen::Vector3d& q : points) {
        if (q.allFinite()) r = std::max(r, (q - centre).norm());
      }
      bound_centre_m_[p] = centre;
      bound_radius_m_[p] = r + capsule_m;
    }
  }

  subject_px_.resize(K);
  subject_depth_.resize(K);
  distractor_px_.resize(K);
  distractor_depth_.resize(K);
  mixed_px_.resize(K);
  mixed_depth_.resize(K);
  mixed_points_.resize(K);
  for (int c = 0; c < rig_.size(); ++c) {
    const Camera& cam = rig_.cameras[c];
    CameraStreams& st = streams_[c];
    CameraFrame2D& view = out->views[c];
    const bool swapped = StepView(c, *out, &view, &out->delivered[c]);
    view.Resize(&l, slots);
    if (!multi_) {
      view.track_ids[0] = 1;
      if (slots > 1) view.track_ids[1] = 2;
    }

    const Eigen::Matrix3d R = cam.Rotation();
    auto project = [&](const std::vector<Eigen::Vector3d>& points, std::vector<Eigen::Vector2d>* px,
                       std::vector<double>* depth) {
      px->resize(K);
      depth->resize(K);
      ProjectPoints(cam, points, *px);
      for (int k = 0; k < K; ++k) (*depth)[k] = (R * points[k] + cam.translation_m).z();
    };
    project(subject_points, &subject_px_, &subject_depth_);
    if (spike_source) project(*spike_source, &distractor_px_, &distractor_depth_);

    // Which keypoints of this view a spike hands to the spike source: the subject's view then
    // shows the source's.
    uint32_t spiked = 0;
    for (const Spike& s : spikes_) {
      if (!(s.views & (1u << c))) continue;
      for (int k : limbs_[s.limb]) spiked |= 1u << k;
    }
    for (int k = 0; k < K; ++k) {
      const bool from_source = (spiked & (1u << k)) != 0;
      mixed_px_[k] = from_source ? distractor_px_[k] : subject_px_[k];
      mixed_depth_[k] = from_source ? distractor_depth_[k] : subject_depth_[k];
      mixed_points_[k] = from_source ? (*spike_source)[k] : subject_points[k];
      if (from_source) out->corruption[static_cast<size_t>(c) * K + k] |= kSynthSpike;
    }

    // The subject, then the visible distractor: the camera's own streams, as ever.
    if (!realistic) {
      WhiteKeypoints(c, 0, st.main, mixed_px_, mixed_depth_, out);
      if (distractor_shown)
        WhiteKeypoints(c, distractor_slot, st.main, distractor_px_, distractor_depth_, out);
    } else {
      PersonView pv;
      pv.px = &mixed_px_;
      pv.depth = &mixed_depth_;
      pv.points = &mixed_points_;
      pv.height_px = ImageHeightPx(subject_px_, subject_depth_);
      pv.offset_px = OffsetPx(c, subject_points, pv.height_px);
      pv.performer = 0;
      pv.not_own = spiked;
      RealisticKeypoints(c, 0, st.main, 0, pv, out);
      if (distractor_shown) {
        PersonView dv;
        dv.px = &distractor_px_;
        dv.depth = &distractor_depth_;
        dv.points = spike_source;
        dv.height_px = ImageHeightPx(distractor_px_, distractor_depth_);
        dv.offset_px = OffsetPx(c, *spike_source, dv.height_px);
        RealisticKeypoints(c, distractor_slot, st.main, 1, dv, out);
      }
    }
    if (swapped) ApplySwap(c, 0, out);

    // Performers 1..: their own streams.
    for (int p = 1; p < N; ++p) {
      const std::vector<Eigen::Vector3d>& points = performers_[p].keypoints[performer_frame_[p]];
      std::vector<Eigen::Vector2d>& px = performer_px_[p];
      std::vector<double>& depth = performer_depth_[p];
      project(points, &px, &depth);
      NoiseState& ns = st.performers[p - 1];
      if (!realistic) {
        WhiteKeypoints(c, p, ns, px, depth, out);
      } else {
        PersonView pv;
        pv.px = &px;
        pv.depth = &depth;
        pv.points = &points;
        pv.height_px = ImageHeightPx(px, depth);
        pv.offset_px = OffsetPx(c, points, pv.height_px);
        pv.performer = p;
        RealisticKeypoints(c, p, ns, 0, pv, out);
      }
      // Swap state: two draws per frame.
      std::mt19937_64& swap_rng = st.performer_swap[p - 1];
      const double swap_start = Uniform(swap_rng), swap_length = Uniform(swap_rng);
      int& left = st.performer_swap_left[p - 1];
      if (left == 0 && swap_start < nc.swap_prob) {
        left = 1 +
               std::min(static_cast<int>(swap_length * nc.swap_max_frames), nc.swap_max_frames - 1);
      }
      if (left > 0) {
        --left;
        ApplySwap(c, p, out);
      }
    }
    if (realistic) st.drift_started = true;

    if (out->delivered[c]) {
      for (int p = 0; p < N; ++p) {
        int detected = 0;
        for (const Keypoint2D& kp : static_cast<const CameraFrame2D&>(view).person(p))
          detected += kp.detected();
        out->people[p].views_seen += detected >= kSynthSeenKeypoints;
      }
    }
    if (!multi_) {
      out->detection_person[c].assign(1, 0);
      if (slots > 1) out->detection_person[c].push_back(-1);
      continue;
    }
    if (!Ghost(c, slots - 1, out)) view.Resize(&l, slots - 1);
    CompactAndShuffle(c, out);
  }
  return true;
}

}  // namespace mocap
