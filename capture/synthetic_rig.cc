#include "capture/synthetic_rig.h"

#include <Eigen/Eigenvalues>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>

#include "ik/fk.h"
#include "ik/input_error.h"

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

// The realistic detector's error factor of a keypoint, by its name.
double KeypointFactor(const std::string& n, const SynthKeypointFactors& f) {
  if (Contains(n, "wrist")) return f.wrist;
  if (Contains(n, "elbow")) return f.elbow;
  if (Contains(n, "shoulder")) return f.shoulder;
  if (Contains(n, "hip")) return f.hip;
  if (Contains(n, "knee")) return f.knee;
  if (Contains(n, "ankle")) return f.ankle;
  if (Contains(n, "toe") || Contains(n, "heel")) return f.foot;
  if (Contains(n, "nose") || Contains(n, "eye") || Contains(n, "ear") || n == "head" ||
      n == "neck")
    return f.face;
  return 1.0;
}

// Parameters (s on p0-p1, t on q0-q1, both clamped to [0, 1]) of the closest points of two
// segments.
void ClosestOnSegments(const Eigen::Vector3d& p0, const Eigen::Vector3d& p1,
                       const Eigen::Vector3d& q0, const Eigen::Vector3d& q1, double* s,
                       double* t) {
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

struct SyntheticRig::CameraStreams {
  std::mt19937_64 noise, dropout, swap, drop, jitter, realistic;
  int swap_left = 0;
  // Realistic detector: the offset's direction, and per (person, keypoint) the drift (in
  // units of its sigma) and the gross error under way.
  Eigen::Vector2d offset_direction = Eigen::Vector2d::UnitX();
  std::vector<Eigen::Vector2d> drift;
  std::vector<Eigen::Vector2d> gross_px;
  std::vector<int> gross_left;
  // Occlusion episodes: 0 visible, 1 hidden and reported, 2 hidden and dropped (decided when
  // the episode starts, kept until it ends: a detector misses a hidden point for a while).
  std::vector<uint8_t> occlusion;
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
  for (const auto& [value, name] :
       {std::pair{f.face, "face"}, {f.shoulder, "shoulder"}, {f.elbow, "elbow"},
        {f.wrist, "wrist"}, {f.hip, "hip"}, {f.knee, "knee"}, {f.ankle, "ankle"},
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

SyntheticRig::SyntheticRig(SynthMotion subject, std::optional<SynthMotion> distractor,
                           const SyntheticRigConfig& config)
    : subject_(std::move(subject)), distractor_(std::move(distractor)), config_(config) {
  config_.ring.Check();
  config_.noise.Check();
  if (subject_.bvh.motion.num_frames < 1)
    throw InputError(kSource, "the subject's clip has no frames");
  MOCAP_CHECK(subject_.map.layout && subject_.map.layout->size() <= 32);
  if (distractor_) {
    if (distractor_->bvh.motion.num_frames < 1)
      throw InputError(kSource, "the distractor's clip has no frames");
    if (distractor_->map.layout != subject_.map.layout) {
      throw InputError(kSource, "the distractor's keypoint map is " +
                                    distractor_->map.layout->name + ", the subject's " +
                                    subject_.map.layout->name);
    }
  }
  frame_period_ns_ = static_cast<int64_t>(std::llround(subject_.bvh.motion.frame_time_s * 1e9));

  // Place the subject: mean root position at the volume centre (horizontally).
  const std::vector<Eigen::Vector3d> path = RootPath(subject_);
  const Eigen::Vector3d centre(config_.ring.centre_m.x(), 0.0, config_.ring.centre_m.z());
  subject_shift_m_ = centre - MeanHorizontal(path);
  double range_m = 0.0;
  Eigen::Matrix2d scatter = Eigen::Matrix2d::Zero();
  const Eigen::Vector3d mean = MeanHorizontal(path);
  for (const Eigen::Vector3d& p : path) {
    const Eigen::Vector2d d(p.x() - mean.x(), p.z() - mean.z());
    range_m = std::max(range_m, d.norm());
    scatter += d * d.transpose();
  }
  radius_m_ = config_.ring.radius_m > 0.0 ? config_.ring.radius_m : std::max(4.0, range_m + 3.0);
  RingRigConfig ring = config_.ring;
  ring.radius_m = radius_m_;
  rig_ = MakeRingRig(ring);

  // Placed ground-truth channels: the shift goes into the root's position channels (file units).
  const Skeleton& s = subject_.bvh.skeleton;
  const JointChannels& root = s.channels(0);
  const Eigen::Vector3d shift_units = subject_shift_m_ / subject_.map.skeleton_unit_m;
  channels_.resize(subject_.bvh.motion.num_frames);
  for (int f = 0; f < subject_.bvh.motion.num_frames; ++f) {
    const double* src = subject_.bvh.motion.frame(f);
    channels_[f].assign(src, src + s.num_channels());
    if (root.has_position()) {
      for (int a = 0; a < 3; ++a) channels_[f][root.position[a]] += shift_units[a];
    }
  }
  if (!root.has_position()) {
    // Shift through the root's offset instead (the skeleton then differs from the file's).
    RawSkeleton raw = s.ToRaw();
    raw.root.offset += shift_units;
    subject_.bvh.skeleton = Skeleton::Build(raw);
  }
  Precompute(subject_, Eigen::Vector3d::Zero(), &subject_kp_);
  if (root.has_position()) {
    for (auto& frame : subject_kp_) {
      for (Eigen::Vector3d& k : frame) k += subject_shift_m_;
    }
  }

  if (distractor_) {
    // Beside the subject, perpendicular to its main direction of travel, and moving with it:
    // each frame the distractor's root is put at the subject's root plus the side offset.
    Eigen::Vector2d side(1.0, 0.0);
    if (range_m > 0.25) {
      const Eigen::SelfAdjointEigenSolver<Eigen::Matrix2d> es(scatter);
      const Eigen::Vector2d travel = es.eigenvectors().col(1);
      side = Eigen::Vector2d(-travel.y(), travel.x());
    }
    distractor_offset_m_ =
        config_.noise.distractor_offset_m * Eigen::Vector3d(side.x(), 0.0, side.y());
    subject_root_m_ = path;
    for (Eigen::Vector3d& p : subject_root_m_) p += subject_shift_m_;
    distractor_root_m_ = RootPath(*distractor_);
    Precompute(*distractor_, Eigen::Vector3d::Zero(), &distractor_kp_);
  }
  limbs_ = Limbs(layout());
  SetUpRealistic();

  streams_.resize(rig_.size());
  const int K = layout().size();
  for (int c = 0; c < rig_.size(); ++c) {
    CameraStreams& st = streams_[c];
    st.noise.seed(StreamSeed(config_.seed, c, 0));
    st.dropout.seed(StreamSeed(config_.seed, c, 1));
    st.swap.seed(StreamSeed(config_.seed, c, 2));
    st.drop.seed(StreamSeed(config_.seed, c, 3));
    st.jitter.seed(StreamSeed(config_.seed, c, 4));
    st.realistic.seed(StreamSeed(config_.seed, c, 6));
    std::mt19937_64 direction(StreamSeed(config_.seed, c, 7));
    const double angle = 2.0 * kPi * Uniform(direction);
    st.offset_direction = Eigen::Vector2d(std::cos(angle), std::sin(angle));
    st.drift.assign(2 * K, Eigen::Vector2d::Zero());
    st.gross_px.assign(2 * K, Eigen::Vector2d::Zero());
    st.gross_left.assign(2 * K, 0);
    st.occlusion.assign(2 * K, 0);
  }
  spike_rng_.seed(StreamSeed(config_.seed, -1, 5));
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
  camera_centres_.clear();
  for (const Camera& c : rig_.cameras) camera_centres_.push_back(c.Centre());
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
  if (!distractor_ || limbs_.empty() ||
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
  out->frame_number = i;
  out->capture_time_ns =
      config_.start_time_ns +
      static_cast<int64_t>(std::llround(i * subject_.bvh.motion.frame_time_s * 1e9));
  out->clip_frame = f;
  out->channels = channels_[f];
  out->keypoints_m = subject_kp_[f];
  out->views.resize(C);
  out->delivered.assign(C, 1);
  out->corruption.assign(static_cast<size_t>(C) * K, 0);

  StepSpikes();
  out->active_spikes = static_cast<int>(spikes_.size());
  if (!distractor_) return nullptr;
  const double t = i * subject_.bvh.motion.frame_time_s;
  const int dn = distractor_->bvh.motion.num_frames;
  // Half a clip ahead, so the same clip as distractor shows a different pose.
  const size_t df =
      static_cast<size_t>((std::llround(t / distractor_->bvh.motion.frame_time_s) + dn / 2) % dn);
  Eigen::Vector3d shift = subject_root_m_[f] - distractor_root_m_[df];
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

void SyntheticRig::WhiteKeypoints(int c, int person, const std::vector<Eigen::Vector2d>& px,
                                  const std::vector<double>& depth, SynthFrame* out) {
  const SynthNoiseConfig& nc = config_.noise;
  const Camera& cam = rig_.cameras[c];
  CameraStreams& st = streams_[c];
  const double confidence_sigma = nc.confidence_sigma();
  const int K = layout().size();
  Span<Keypoint2D> kp = out->views[c].person(person);
  for (int k = 0; k < K; ++k) {
    // Fixed draws per keypoint: two for the noise, one for its spread, one for dropout.
    const double n1 = Normal(st.noise), n2 = Normal(st.noise), spread = Normal(st.noise);
    const double u_drop = Uniform(st.dropout);
    uint8_t& flags = out->corruption[static_cast<size_t>(c) * K + k];
    const double sigma = nc.noise_scale * nc.pixel_sigma_px * std::max(depth[k], 0.0) /
                         radius_m_ * std::exp(nc.sigma_spread * spread);
    const double x = px[k].x() + sigma * n1;
    const double y = px[k].y() + sigma * n2;
    if (!std::isfinite(x) || !std::isfinite(y) || !(depth[k] > 0.0) || !cam.InImage(x, y)) {
      kp[k] = Keypoint2D{};
      if (person == 0) flags |= kSynthOutOfImage;
      continue;
    }
    if (u_drop < nc.dropout_prob) {
      kp[k] = Keypoint2D{};
      if (person == 0) flags |= kSynthDropout;
      continue;
    }
    const double confidence = std::max(
        0.01, std::exp(-sigma * sigma / (2.0 * confidence_sigma * confidence_sigma)));
    kp[k] = Keypoint2D{static_cast<float>(x), static_cast<float>(y),
                       static_cast<float>(confidence)};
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

double SyntheticRig::OffsetPx(int c, const std::vector<Eigen::Vector3d>& points,
                              double height_px) const {
  const SynthNoiseConfig& nc = config_.noise;
  const double front = nc.offset_front_frac, back = nc.offset_back_frac;
  double cos_view = 1.0;
  if (left_hip_ >= 0 && right_hip_ >= 0 && left_shoulder_ >= 0 && right_shoulder_ >= 0) {
    // Facing direction: (left - right) x up (Y up, right-handed).
    const Eigen::Vector3d across = points[left_hip_] - points[right_hip_] +
                                   points[left_shoulder_] - points[right_shoulder_];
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

void SyntheticRig::RealisticKeypoints(int c, int person, const PersonView& pv,
                                      SynthFrame* out) {
  const SynthNoiseConfig& nc = config_.noise;
  const Camera& cam = rig_.cameras[c];
  CameraStreams& st = streams_[c];
  const int K = layout().size();
  const double rho = std::exp(-subject_.bvh.motion.frame_time_s / nc.drift_time_s);
  const double innovation = std::sqrt(1.0 - rho * rho);
  const double drift_weight = std::sqrt(nc.drift_share);
  const double white_weight = std::sqrt(1.0 - nc.drift_share);
  const Eigen::Vector2d offset = pv.offset_px * st.offset_direction;
  Span<Keypoint2D> kp = out->views[c].person(person);
  for (int k = 0; k < K; ++k) {
    // Fixed draws per keypoint: drift (2), white (2), gross error (4), confidence, occlusion;
    // and one for dropout.
    const double d1 = Normal(st.realistic), d2 = Normal(st.realistic);
    const double w1 = Normal(st.realistic), w2 = Normal(st.realistic);
    const double g_start = Uniform(st.realistic), g_length = Uniform(st.realistic);
    const double g_angle = Uniform(st.realistic), g_size = Uniform(st.realistic);
    const double n_confidence = Normal(st.realistic), u_occluded = Uniform(st.realistic);
    const double u_drop = Uniform(st.dropout);
    const size_t state = static_cast<size_t>(person) * K + k;
    Eigen::Vector2d& drift = st.drift[state];
    drift = st.drift_started ? Eigen::Vector2d(rho * drift + innovation * Eigen::Vector2d(d1, d2))
                             : Eigen::Vector2d(d1, d2);
    if (st.gross_left[state] == 0 && g_start < nc.gross_rate) {
      st.gross_left[state] =
          1 + std::min(static_cast<int>(g_length * nc.gross_max_frames), nc.gross_max_frames - 1);
      const double size = nc.noise_scale * pv.height_px *
                          (nc.gross_min_frac + (nc.gross_max_frac - nc.gross_min_frac) * g_size);
      st.gross_px[state] =
          size * Eigen::Vector2d(std::cos(2.0 * kPi * g_angle), std::sin(2.0 * kPi * g_angle));
    }
    Eigen::Vector2d gross = Eigen::Vector2d::Zero();
    if (st.gross_left[state] > 0) {
      gross = st.gross_px[state];
      --st.gross_left[state];
    }

    uint8_t& flags = out->corruption[static_cast<size_t>(c) * K + k];
    const bool occluded = Occluded(c, *pv.points, k);
    if (person == 0 && occluded) flags |= kSynthOccluded;
    uint8_t& episode = st.occlusion[state];
    if (!occluded) {
      episode = 0;
    } else if (episode == 0) {
      episode = u_occluded < nc.occluded_drop_prob ? 2 : 1;
    }
    const double sigma = nc.noise_scale * nc.error_height_frac * pv.height_px * keypoint_factor_[k];
    Eigen::Vector2d error =
        sigma * (drift_weight * drift + white_weight * Eigen::Vector2d(w1, w2));
    if (occluded) error *= nc.occluded_error_factor;
    error += offset + gross;
    const double x = (*pv.px)[k].x() + error.x();
    const double y = (*pv.px)[k].y() + error.y();
    if (!std::isfinite(x) || !std::isfinite(y) || !((*pv.depth)[k] > 0.0) || !cam.InImage(x, y)) {
      kp[k] = Keypoint2D{};
      if (person == 0) flags |= kSynthOutOfImage;
      continue;
    }
    if (u_drop < nc.dropout_prob || episode == 2) {
      kp[k] = Keypoint2D{};
      if (person == 0 && u_drop < nc.dropout_prob) flags |= kSynthDropout;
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

void SyntheticRig::ApplySwap(int c, SynthFrame* out) const {
  const KeypointLayout& l = layout();
  const size_t base = static_cast<size_t>(c) * l.size();
  Span<Keypoint2D> kp = out->views[c].person(0);
  for (const auto& [left, right] : l.left_right) {
    std::swap(kp[left], kp[right]);
    std::swap(out->corruption[base + left], out->corruption[base + right]);
    out->corruption[base + left] |= kSynthSwapped;
    out->corruption[base + right] |= kSynthSwapped;
  }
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
  const std::vector<Eigen::Vector3d>* distractor = BeginFrame(i, f, out);
  const int people = distractor && nc.distractor_visible ? 2 : 1;

  subject_px_.resize(K);
  subject_depth_.resize(K);
  distractor_px_.resize(K);
  distractor_depth_.resize(K);
  mixed_px_.resize(K);
  mixed_depth_.resize(K);
  mixed_points_.resize(K);
  for (int c = 0; c < rig_.size(); ++c) {
    const Camera& cam = rig_.cameras[c];
    CameraFrame2D& view = out->views[c];
    const bool swapped = StepView(c, *out, &view, &out->delivered[c]);
    view.Resize(&l, people);
    view.track_ids[0] = 1;
    if (people > 1) view.track_ids[1] = 2;

    const Eigen::Matrix3d R = cam.Rotation();
    auto project = [&](const std::vector<Eigen::Vector3d>& points, std::vector<Eigen::Vector2d>* px,
                       std::vector<double>* depth) {
      ProjectPoints(cam, points, *px);
      for (int k = 0; k < K; ++k) (*depth)[k] = (R * points[k] + cam.translation_m).z();
    };
    project(subject_kp_[f], &subject_px_, &subject_depth_);
    if (distractor) project(*distractor, &distractor_px_, &distractor_depth_);

    // Which keypoints of this view a spike hands to the distractor: the subject's view then
    // shows the distractor's.
    uint32_t spiked = 0;
    for (const Spike& s : spikes_) {
      if (!(s.views & (1u << c))) continue;
      for (int k : limbs_[s.limb]) spiked |= 1u << k;
    }
    for (int k = 0; k < K; ++k) {
      const bool from_distractor = (spiked & (1u << k)) != 0;
      mixed_px_[k] = from_distractor ? distractor_px_[k] : subject_px_[k];
      mixed_depth_[k] = from_distractor ? distractor_depth_[k] : subject_depth_[k];
      mixed_points_[k] = from_distractor ? (*distractor)[k] : subject_kp_[f][k];
      if (from_distractor) out->corruption[static_cast<size_t>(c) * K + k] |= kSynthSpike;
    }

    for (int p = 0; p < people; ++p) {
      const std::vector<Eigen::Vector2d>& px = p == 0 ? mixed_px_ : distractor_px_;
      const std::vector<double>& depth = p == 0 ? mixed_depth_ : distractor_depth_;
      if (!realistic) {
        WhiteKeypoints(c, p, px, depth, out);
        continue;
      }
      PersonView pv;
      pv.px = &px;
      pv.depth = &depth;
      pv.points = p == 0 ? &mixed_points_ : distractor;
      const std::vector<Eigen::Vector3d>& own = p == 0 ? subject_kp_[f] : *distractor;
      pv.height_px = p == 0 ? ImageHeightPx(subject_px_, subject_depth_)
                            : ImageHeightPx(distractor_px_, distractor_depth_);
      pv.offset_px = OffsetPx(c, own, pv.height_px);
      RealisticKeypoints(c, p, pv, out);
    }
    if (realistic) streams_[c].drift_started = true;
    if (swapped) ApplySwap(c, out);
  }
  return true;
}

}  // namespace mocap
