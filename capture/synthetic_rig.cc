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

}  // namespace

struct SyntheticRig::CameraStreams {
  std::mt19937_64 noise, dropout, swap, drop, jitter;
  int swap_left = 0;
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

  streams_.resize(rig_.size());
  for (int c = 0; c < rig_.size(); ++c) {
    CameraStreams& st = streams_[c];
    st.noise.seed(StreamSeed(config_.seed, c, 0));
    st.dropout.seed(StreamSeed(config_.seed, c, 1));
    st.swap.seed(StreamSeed(config_.seed, c, 2));
    st.drop.seed(StreamSeed(config_.seed, c, 3));
    st.jitter.seed(StreamSeed(config_.seed, c, 4));
  }
  spike_rng_.seed(StreamSeed(config_.seed, -1, 5));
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

bool SyntheticRig::Next(SynthFrame* out) {
  const int clip_n = clip_frames();
  if (!config_.loop && next_frame_ >= clip_n) return false;
  const int64_t i = next_frame_++;
  const int f = static_cast<int>(i % clip_n);
  const SynthNoiseConfig& nc = config_.noise;
  const double confidence_sigma = nc.confidence_sigma();
  const KeypointLayout& l = layout();
  const int K = l.size();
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

  const std::vector<Eigen::Vector3d>* distractor = nullptr;
  if (distractor_) {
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
    distractor = &distractor_points_;
  }
  const int people = distractor && nc.distractor_visible ? 2 : 1;

  subject_px_.resize(K);
  subject_depth_.resize(K);
  distractor_px_.resize(K);
  distractor_depth_.resize(K);
  const double reference_depth = radius_m_;

  for (int c = 0; c < C; ++c) {
    const Camera& cam = rig_.cameras[c];
    CameraStreams& st = streams_[c];
    CameraFrame2D& view = out->views[c];
    view.camera = c;
    view.frame_number = i;
    view.capture_time_ns = out->capture_time_ns;
    view.Resize(&l, people);
    view.track_ids[0] = 1;
    if (people > 1) view.track_ids[1] = 2;

    // Frame drop and arrival: one draw each per frame.
    out->delivered[c] = Uniform(st.drop) >= nc.frame_drop_prob;
    const double jitter = Normal(st.jitter);
    const double arrival_ms = std::max(0.0, nc.latency_ms + nc.jitter_ms * jitter);
    view.arrival_time_ns =
        out->capture_time_ns + static_cast<int64_t>(std::llround(arrival_ms * 1e6));

    // Swap state: one draw per frame.
    const double swap_start = Uniform(st.swap);
    const double swap_length = Uniform(st.swap);
    if (st.swap_left == 0 && swap_start < nc.swap_prob) {
      st.swap_left =
          1 + std::min(static_cast<int>(swap_length * nc.swap_max_frames), nc.swap_max_frames - 1);
    }
    const bool swapped = st.swap_left > 0;
    if (swapped) --st.swap_left;

    const Eigen::Matrix3d R = cam.Rotation();
    auto project = [&](const std::vector<Eigen::Vector3d>& points, std::vector<Eigen::Vector2d>* px,
                       std::vector<double>* depth) {
      ProjectPoints(cam, points, *px);
      for (int k = 0; k < K; ++k) (*depth)[k] = (R * points[k] + cam.translation_m).z();
    };
    project(subject_kp_[f], &subject_px_, &subject_depth_);
    if (distractor) project(*distractor, &distractor_px_, &distractor_depth_);

    // Which keypoints of this view a spike hands to the distractor.
    uint32_t spiked = 0;
    for (const Spike& s : spikes_) {
      if (!(s.views & (1u << c))) continue;
      for (int k : limbs_[s.limb]) spiked |= 1u << k;
    }

    for (int p = 0; p < people; ++p) {
      Span<Keypoint2D> kp = view.person(p);
      for (int k = 0; k < K; ++k) {
        // Fixed draws per keypoint: two for the noise, one for its spread, one for dropout.
        const double n1 = Normal(st.noise), n2 = Normal(st.noise), spread = Normal(st.noise);
        const double u_drop = Uniform(st.dropout);
        const bool from_distractor = p == 1 || (p == 0 && (spiked & (1u << k)));
        const Eigen::Vector2d& clean = from_distractor ? distractor_px_[k] : subject_px_[k];
        const double depth = from_distractor ? distractor_depth_[k] : subject_depth_[k];
        uint8_t& flags = out->corruption[static_cast<size_t>(c) * K + k];
        if (p == 0 && from_distractor) flags |= kSynthSpike;
        const double sigma = nc.pixel_sigma_px * std::max(depth, 0.0) / reference_depth *
                             std::exp(nc.sigma_spread * spread);
        const double x = clean.x() + sigma * n1;
        const double y = clean.y() + sigma * n2;
        if (!std::isfinite(x) || !std::isfinite(y) || !(depth > 0.0) || !cam.InImage(x, y)) {
          kp[k] = Keypoint2D{};
          if (p == 0) flags |= kSynthOutOfImage;
          continue;
        }
        if (u_drop < nc.dropout_prob) {
          kp[k] = Keypoint2D{};
          if (p == 0) flags |= kSynthDropout;
          continue;
        }
        const double confidence = std::max(
            0.01,
            std::exp(-sigma * sigma / (2.0 * confidence_sigma * confidence_sigma)));
        kp[k] = Keypoint2D{static_cast<float>(x), static_cast<float>(y),
                           static_cast<float>(confidence)};
      }
    }
    if (swapped) {
      Span<Keypoint2D> kp = view.person(0);
      for (const auto& [left, right] : l.left_right) {
        std::swap(kp[left], kp[right]);
        std::swap(out->corruption[static_cast<size_t>(c) * K + left],
                  out->corruption[static_cast<size_t>(c) * K + right]);
        out->corruption[static_cast<size_t>(c) * K + left] |= kSynthSwapped;
        out->corruption[static_cast<size_t>(c) * K + right] |= kSynthSwapped;
      }
    }
  }
  return true;
}

}  // namespace mocap
