#include "service/eval/pipeline_evaluation.h"

#include <algorithm>
#include <map>
#include <atomic>
#include <cmath>
#include <exception>
#include <filesystem>
#include <functional>
#include <limits>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <thread>
#include <utility>

#include "capture/reprojection.h"
#include "denoise/offline_filter.h"
#include "ik/bvh.h"
#include "ik/fk.h"
#include "ik/input_error.h"
#include "ik/keypoint_map.h"
#include "ik/median.h"
#include "ik/resample.h"
#include "ik/rotation.h"
#include "service/output/skeleton_wire.h"
#include "service/pipeline/pose_filter.h"
#include "service/pipeline/processor.h"
#include "service/sources/source.h"
#include "service/sources/synthetic_source.h"

namespace mocap {
namespace {

using json = nlohmann::json;

// FNV-1a (64 bit) of the file's base name: its rig's seed does not depend on what else runs.
uint64_t NameHash(const std::string& path) {
  uint64_t h = 14695981039346656037ull;
  for (unsigned char c : std::filesystem::path(path).filename().string()) {
    h ^= c;
    h *= 1099511628211ull;
  }
  return h;
}

// The IK's free root (ik/ik_solver.h): the joint nearest above the first branching joint, or
// that joint, with position channels; the root when none has.
int FreeRoot(const Skeleton& skeleton) {
  std::vector<int> children(skeleton.num_joints(), 0);
  for (int j = 1; j < skeleton.num_joints(); ++j) ++children[skeleton.parent(j)];
  int branch = 0;
  while (branch < skeleton.num_joints() && children[branch] < 2) ++branch;
  if (branch == skeleton.num_joints()) branch = 0;
  for (int j = branch; j >= 0; j = skeleton.parent(j)) {
    if (skeleton.channels(j).has_position()) return j;
  }
  return 0;
}

// A joint whose orientation the keypoints constrain: rotation channels, at or below the free
// root, and carrying keypoints (bound to it off its origin, or its children's origins where
// their subtree holds a bound keypoint). With two of them not in line with its origin the
// whole orientation is constrained (`full`); with all of them in line only the direction of
// `axis` (in the joint's frame): the twist about a bone is not seen by keypoints on the bone.
struct AngleJoint {
  int joint = 0;
  bool full = false;
  Eigen::Vector3d axis = Eigen::Vector3d::UnitX();
};

std::vector<AngleJoint> AngleJoints(const Skeleton& skeleton, const KeypointMap& map,
                                    int free_root) {
  auto holds_keypoint = [&](int top) {
    for (const KeypointBinding& b : map.bindings)
      if (b.bound() && skeleton.IsAncestorOrSelf(top, b.joint)) return true;
    return false;
  };
  std::vector<AngleJoint> joints;
  for (int j = 0; j < skeleton.num_joints(); ++j) {
    if (!skeleton.channels(j).has_rotation() || !skeleton.IsAncestorOrSelf(free_root, j)) continue;
    std::vector<Eigen::Vector3d> anchors;
    for (const KeypointBinding& b : map.bindings)
      if (b.joint == j && b.offset.norm() > 0) anchors.push_back(b.offset);
    for (int c = j + 1; c < skeleton.num_joints(); ++c)
      if (skeleton.parent(c) == j && skeleton.offset(c).norm() > 0 && holds_keypoint(c))
        anchors.push_back(skeleton.offset(c));
    if (anchors.empty()) continue;
    AngleJoint a;
    a.joint = j;
    a.axis = anchors[0].normalized();
    for (size_t i = 1; i < anchors.size() && !a.full; ++i)
      a.full = a.axis.cross(anchors[i].normalized()).norm() > 0.1;  // more than ~6 degrees apart
    joints.push_back(a);
  }
  return joints;
}

// What a pose gives the metrics: keypoints (metres, NaN where unbound) and, per angle joint,
// its orientation in the world (full) or the world direction of its axis.
struct PosePoints {
  bool tracked = false;
  std::vector<Eigen::Vector3d> keypoints_m;
  std::vector<Eigen::Quaterniond> orientations;
  std::vector<Eigen::Vector3d> directions;
};

void FillPose(const Skeleton& skeleton, const KeypointMap& map, const LocalPose& local,
              const std::vector<AngleJoint>& angle_joints, WorldPose* world, PosePoints* out) {
  ForwardKinematics(skeleton, local, world);
  KeypointsFromPose(map, *world, &out->keypoints_m);
  out->orientations.resize(angle_joints.size());
  out->directions.resize(angle_joints.size());
  for (size_t i = 0; i < angle_joints.size(); ++i) {
    const Eigen::Quaterniond& q = world->orientation[angle_joints[i].joint];
    out->orientations[i] = q;
    out->directions[i] = q * angle_joints[i].axis;
  }
  out->tracked = true;
}

// Degrees between what the keypoints constrain of two poses' joint.
double AngleError(const PosePoints& a, const PosePoints& b, size_t i, bool full) {
  if (full) return GeodesicDistanceDeg(a.orientations[i], b.orientations[i]);
  const double c = std::clamp(a.directions[i].dot(b.directions[i]), -1.0, 1.0);
  return std::acos(c) * 180.0 / M_PI;
}

struct Accumulator {
  double keypoint_m = 0, centred_m = 0, slow_m = 0, angle_deg = 0, accel_m = 0, jitter_m = 0;
  ReprojectionHistogram reprojection;
  bool reprojection_measured = false;   // false: no cameras
  std::vector<double> joint_angle_deg;  // per angle joint
  int64_t keypoints = 0, angles = 0, accels = 0, bad = 0, tracked = 0, frames = 0;

  void Add(const Accumulator& o) {
    keypoint_m += o.keypoint_m;
    centred_m += o.centred_m;
    slow_m += o.slow_m;
    angle_deg += o.angle_deg;
    accel_m += o.accel_m;
    jitter_m += o.jitter_m;
    reprojection.Merge(o.reprojection);
    reprojection_measured = reprojection_measured || o.reprojection_measured;
    joint_angle_deg.resize(std::max(joint_angle_deg.size(), o.joint_angle_deg.size()), 0.0);
    for (size_t i = 0; i < o.joint_angle_deg.size(); ++i)
      joint_angle_deg[i] += o.joint_angle_deg[i];
    keypoints += o.keypoints;
    angles += o.angles;
    accels += o.accels;
    bad += o.bad;
    tracked += o.tracked;
    frames += o.frames;
  }
  PipelineMetrics Result() const {
    auto ratio = [](double a, int64_t n) { return n > 0 ? a / static_cast<double>(n) : 0.0; };
    PipelineMetrics m;
    m.mpjpe_mm = 1000 * ratio(keypoint_m, keypoints);
    m.mpjpe_centred_mm = 1000 * ratio(centred_m, keypoints);
    m.slow_error_mm = 1000 * ratio(slow_m, keypoints);
    m.angle_err_deg = ratio(angle_deg, angles);
    m.accel_mm = 1000 * ratio(accel_m, accels);
    m.jitter_mm = 1000 * ratio(jitter_m, accels);
    m.bad_frame_pct = 100 * ratio(static_cast<double>(bad), frames);
    m.tracked_pct = 100 * ratio(static_cast<double>(tracked), frames);
    if (reprojection_measured) m.reprojection_px = reprojection.Median();
    m.frames = frames;
    const int64_t tracked_frames = angles / std::max<int64_t>(1, joint_angle_deg.size());
    for (double a : joint_angle_deg) m.angle_err_per_joint_deg.push_back(ratio(a, tracked_frames));
    return m;
  }
};

// Per frame, the error of each of `keypoints` (estimate - truth); empty where not tracked.
std::vector<std::vector<Eigen::Vector3d>> ErrorsOf(const std::vector<PosePoints>& truth,
                                                   const std::vector<PosePoints>& estimate,
                                                   const std::vector<int>& keypoints) {
  std::vector<std::vector<Eigen::Vector3d>> errors(truth.size());
  for (size_t t = 0; t < truth.size(); ++t) {
    if (!estimate[t].tracked) continue;
    for (int k : keypoints)
      errors[t].push_back(estimate[t].keypoints_m[k] - truth[t].keypoints_m[k]);
  }
  return errors;
}

// Sum over the tracked frames and `keypoints` of the slow error (SlowErrorSum below).
double SlowErrorOf(const std::vector<PosePoints>& truth, const std::vector<PosePoints>& estimate,
                   const std::vector<int>& keypoints, double sigma_frames) {
  return SlowErrorSum(ErrorsOf(truth, estimate, keypoints), sigma_frames);
}

// One keypoint in one frame of the IK output, for PipelineEvalConfig::confidence_bands.
struct KeypointSample {
  float confidence = 0, error_m = 0, slow_m = 0, fast_m = 0;
};

// Every tracked keypoint of `estimate` with the confidence of the joint it is bound to
// (`joint_confidence`: per frame, per skeleton joint, as the wire carried it).
std::vector<KeypointSample> KeypointSamples(const std::vector<PosePoints>& truth,
                                            const std::vector<PosePoints>& estimate,
                                            const std::vector<std::vector<float>>& joint_confidence,
                                            const KeypointMap& map,
                                            const std::vector<int>& keypoints, double fps) {
  const std::vector<std::vector<Eigen::Vector3d>> errors = ErrorsOf(truth, estimate, keypoints);
  const std::vector<std::vector<Eigen::Vector3d>> slow =
      SlowErrorParts(errors, kSlowErrorSigmaS * fps);
  std::vector<KeypointSample> samples;
  for (size_t t = 0; t < errors.size(); ++t) {
    for (size_t i = 0; i < errors[t].size(); ++i) {
      const size_t joint =
          static_cast<size_t>(map.bindings[static_cast<size_t>(keypoints[i])].joint);
      if (joint >= joint_confidence[t].size()) continue;  // a pose without its confidences
      samples.push_back({joint_confidence[t][joint], static_cast<float>(errors[t][i].norm()),
                         static_cast<float>(slow[t][i].norm()),
                         static_cast<float>((errors[t][i] - slow[t][i]).norm())});
    }
  }
  return samples;
}

// The samples of every file cut into `bands` of equal count, lowest confidence first.
std::vector<ConfidenceBand> ConfidenceBands(std::vector<KeypointSample> samples, int bands) {
  std::sort(samples.begin(), samples.end(), [](const KeypointSample& a, const KeypointSample& b) {
    return a.confidence < b.confidence;
  });
  std::vector<ConfidenceBand> out;
  const size_t n = samples.size();
  for (int b = 0; b < bands; ++b) {
    const size_t begin = n * static_cast<size_t>(b) / static_cast<size_t>(bands);
    const size_t end = n * static_cast<size_t>(b + 1) / static_cast<size_t>(bands);
    if (begin == end) continue;
    ConfidenceBand band;
    band.confidence_min = samples[begin].confidence;
    band.confidence_max = samples[end - 1].confidence;
    band.keypoints = static_cast<int64_t>(end - begin);
    double error = 0, slow = 0, fast = 0;
    for (size_t i = begin; i < end; ++i) {
      error += samples[i].error_m;
      slow += samples[i].slow_m;
      fast += samples[i].fast_m;
    }
    band.mpjpe_mm = 1000 * error / static_cast<double>(band.keypoints);
    band.slow_error_mm = 1000 * slow / static_cast<double>(band.keypoints);
    band.fast_error_mm = 1000 * fast / static_cast<double>(band.keypoints);
    out.push_back(band);
  }
  return out;
}

// Compares one run's output with the truth, frame by frame. fps: the frames' rate.
Accumulator Compare(const std::vector<PosePoints>& truth, const std::vector<PosePoints>& estimate,
                    const std::vector<AngleJoint>& angle_joints, const std::vector<int>& keypoints,
                    double bad_frame_m, double fps) {
  Accumulator acc;
  const size_t n = truth.size();
  acc.frames = static_cast<int64_t>(n);
  acc.joint_angle_deg.assign(angle_joints.size(), 0.0);
  for (size_t t = 0; t < n; ++t) {
    const PosePoints& e = estimate[t];
    if (!e.tracked) {
      ++acc.bad;
      continue;
    }
    ++acc.tracked;
    double worst = 0;
    Eigen::Vector3d mean_offset = Eigen::Vector3d::Zero();
    for (int k : keypoints) {
      const double d = (e.keypoints_m[k] - truth[t].keypoints_m[k]).norm();
      acc.keypoint_m += d;
      worst = std::max(worst, d);
      mean_offset += e.keypoints_m[k] - truth[t].keypoints_m[k];
    }
    mean_offset /= std::max<double>(1, keypoints.size());
    for (int k : keypoints)
      acc.centred_m += (e.keypoints_m[k] - truth[t].keypoints_m[k] - mean_offset).norm();
    acc.keypoints += static_cast<int64_t>(keypoints.size());
    if (worst > bad_frame_m) ++acc.bad;
    for (size_t i = 0; i < angle_joints.size(); ++i) {
      const double d = AngleError(e, truth[t], i, angle_joints[i].full);
      acc.angle_deg += d;
      acc.joint_angle_deg[i] += d;
    }
    acc.angles += static_cast<int64_t>(angle_joints.size());
    if (t >= 2 && estimate[t - 1].tracked && estimate[t - 2].tracked) {
      for (int k : keypoints) {
        auto accel = [&](const std::vector<PosePoints>& p) {
          return p[t].keypoints_m[k] - 2 * p[t - 1].keypoints_m[k] + p[t - 2].keypoints_m[k];
        };
        acc.accel_m += (accel(estimate) - accel(truth)).norm();
        acc.jitter_m += accel(estimate).norm();
      }
      acc.accels += static_cast<int64_t>(keypoints.size());
    }
  }
  acc.slow_m = SlowErrorOf(truth, estimate, keypoints, kSlowErrorSigmaS * fps);
  return acc;
}

// Per truth frame and camera, the keypoints of the performer's own detection (empty where the
// camera reported none): of the people a view holds (the rig's distractor and ghosts are
// others), the one whose keypoints lie nearest, by their median, the projections of the truth.
using PerformerDetections = std::vector<std::vector<std::vector<Keypoint2D>>>;

PerformerDetections DetectionsOf(const std::vector<std::unique_ptr<InputEvent>>& events,
                                 const std::vector<PosePoints>& truth, const Rig& cameras,
                                 const std::vector<int>& keypoints) {
  PerformerDetections out(truth.size(), std::vector<std::vector<Keypoint2D>>(cameras.size()));
  std::vector<Eigen::Vector3d> points(keypoints.size());
  std::vector<Eigen::Vector2d> pixels(keypoints.size());
  std::vector<double> distances;
  for (const std::unique_ptr<InputEvent>& e : events) {
    const CameraFrame2D& view = e->camera;
    if (e->kind != InputEvent::Kind::kCamera || view.frame_number < 0 ||
        view.frame_number >= static_cast<int64_t>(truth.size()) || view.camera < 0 ||
        view.camera >= cameras.size())
      continue;
    const PosePoints& t = truth[static_cast<size_t>(view.frame_number)];
    for (size_t i = 0; i < keypoints.size(); ++i) points[i] = t.keypoints_m[keypoints[i]];
    ProjectPoints(cameras.cameras[view.camera], Span<const Eigen::Vector3d>(points),
                  Span<Eigen::Vector2d>(pixels));
    int best = -1;
    double best_median = std::numeric_limits<double>::infinity();
    for (int p = 0; p < view.num_people; ++p) {
      const Span<const Keypoint2D> person = view.person(p);
      distances.clear();
      for (size_t i = 0; i < keypoints.size(); ++i) {
        const Keypoint2D& k = person[keypoints[i]];
        if (k.detected()) distances.push_back((Eigen::Vector2d(k.x, k.y) - pixels[i]).norm());
      }
      if (distances.empty()) continue;
      const double median = MedianInPlace(&distances);
      if (median < best_median) {
        best_median = median;
        best = p;
      }
    }
    if (best < 0) continue;
    const Span<const Keypoint2D> person = view.person(best);
    out[static_cast<size_t>(view.frame_number)][static_cast<size_t>(view.camera)].assign(
        person.begin(), person.end());
  }
  return out;
}

// PipelineMetrics::reprojection_px of one run: every tracked frame's output keypoints projected
// into each camera and compared with the performer's detection there, into `acc`'s histogram.
void AddReprojection(const std::vector<PosePoints>& estimate, const PerformerDetections& detections,
                     const Rig& cameras, const std::vector<int>& keypoints, Accumulator* acc) {
  acc->reprojection_measured = true;
  for (size_t t = 0; t < estimate.size(); ++t) {
    if (!estimate[t].tracked) continue;
    for (int c = 0; c < cameras.size(); ++c) {
      const std::vector<Keypoint2D>& seen = detections[t][static_cast<size_t>(c)];
      if (!seen.empty())
        acc->reprojection.Add(cameras.cameras[c], estimate[t].keypoints_m, seen, keypoints);
    }
  }
}

// A keypoint map for `skeleton`, its errors naming the BVH file it is for.
KeypointMap MapFor(const std::string& map_path, const Skeleton& skeleton,
                   const std::string& bvh_path) {
  try {
    return LoadKeypointMap(map_path, skeleton);
  } catch (const InputError& e) {
    throw InputError(bvh_path,
                     std::string("skeleton does not fit the keypoint map (") + e.what() + ")");
  }
}

// Same joints (names, order) and channels.
bool SameLayout(const Skeleton& a, const Skeleton& b) {
  if (a.num_joints() != b.num_joints() || a.num_channels() != b.num_channels()) return false;
  for (int j = 0; j < a.num_joints(); ++j) {
    if (a.name(j) != b.name(j) || a.channel_types(j) != b.channel_types(j)) return false;
  }
  return true;
}

struct Run {
  std::string method;
  int lookahead;
};

struct Shared {
  const PipelineEvalConfig* config;
  std::vector<Run> runs;
  std::optional<Skeleton> skeleton;  // --skeleton
  std::vector<double> rest_channels;
};

// Camera events of one file's rig as mocapd's synthetic source makes them (through the
// detector message, in arrival order, stamped with the pipeline clock).
std::vector<std::unique_ptr<InputEvent>> RigEvents(std::unique_ptr<SyntheticRig> rig) {
  const int cameras = static_cast<int>(rig->rig().size());
  const size_t capacity = static_cast<size_t>(rig->clip_frames() + 8) * cameras;
  SyntheticInputConfig input;
  input.loop = false;
  input.realtime = false;
  SyntheticSource source(input, std::move(rig));
  std::atomic<bool> stop{false};
  InputQueue queue(capacity, FullPolicy::kBlock);
  InputPool pool;
  PipelineStatsCollector stats(16);
  SourceContext ctx;
  ctx.stop = &stop;
  ctx.queue = &queue;
  ctx.pool = &pool;
  ctx.stats = &stats;
  source.Run(ctx);
  std::vector<std::unique_ptr<InputEvent>> events;
  int64_t clock_ns = std::numeric_limits<int64_t>::min();
  while (std::optional<std::unique_ptr<InputEvent>> e = queue.TryPop()) {
    // What the daemon's processing thread does with the clock of a simulated source.
    clock_ns = std::max(clock_ns, (*e)->arrival_ns);
    (*e)->arrival_ns = clock_ns;
    (*e)->camera.arrival_time_ns = clock_ns;
    events.push_back(std::move(*e));
  }
  return events;
}

// Fills the frames the pipeline did not track with the nearest earlier one (the first ones with
// the first tracked) and writes the motion to dir/<the clip's file name>.
void WriteIkOutput(const std::string& clip_path, const std::string& dir, const Skeleton& skeleton,
                   const std::vector<PosePoints>& estimate, Motion* motion) {
  const auto first = std::find_if(estimate.begin(), estimate.end(),
                                  [](const PosePoints& p) { return p.tracked; });
  if (first == estimate.end()) throw InputError(clip_path, "the IK tracked no frame to write");
  int held = static_cast<int>(first - estimate.begin());
  for (int t = 0; t < motion->num_frames; ++t) {
    if (estimate[t].tracked) {
      held = t;
    } else {
      std::copy(motion->frame(held), motion->frame(held) + motion->num_channels,
                motion->frame(t));
    }
  }
  WriteBvh((std::filesystem::path(dir) / std::filesystem::path(clip_path).filename()).string(),
           skeleton, *motion);
}

// One file made ready: its clip (at the evaluation's rate), skeleton, maps, rest pose.
struct FileSetup {
  Bvh bvh;
  const Skeleton* skeleton = nullptr;  // the pipeline's: --skeleton or the clip's own
  KeypointMap truth_map, map;
  std::vector<double> rest;
  int free_root = 0;
  std::vector<AngleJoint> angle_joints, truth_joints;
  std::vector<int> keypoints;  // bound in both maps
};

FileSetup PrepareFile(const std::string& path, const Shared& shared) {
  const PipelineEvalConfig& config = *shared.config;
  FileSetup f;
  f.bvh = ReadBvhClip(path);
  if (config.fps > 0) {
    // The rig films at the clip's rate: the clip resampled to the rate under test.
    f.bvh.motion = ResampleMotion(f.bvh.skeleton, f.bvh.motion, config.fps);
  }
  f.skeleton = shared.skeleton ? &*shared.skeleton : &f.bvh.skeleton;
  const Skeleton& skeleton = *f.skeleton;
  if (!SameLayout(skeleton, f.bvh.skeleton)) {
    throw InputError(path,
                     "skeleton differs from " + config.skeleton_path + "'s (joints or channels)");
  }
  f.truth_map = MapFor(config.keypoint_map_path, f.bvh.skeleton, path);
  f.map = MapFor(config.keypoint_map_path, skeleton, path);
  if (f.bvh.motion.num_frames < 3) throw InputError(path, "fewer than 3 frames");
  f.rest = shared.rest_channels;
  if (config.rest_pose_path.empty()) {
    f.rest.assign(f.bvh.motion.frame(0), f.bvh.motion.frame(0) + f.bvh.motion.num_channels);
  } else if (static_cast<int>(f.rest.size()) != skeleton.num_channels()) {
    throw InputError(path, "skeleton has " + std::to_string(skeleton.num_channels()) +
                               " channels, the rest pose " + config.rest_pose_path + " " +
                               std::to_string(f.rest.size()));
  }
  f.free_root = FreeRoot(skeleton);
  f.angle_joints = AngleJoints(skeleton, f.map, f.free_root);
  f.truth_joints = AngleJoints(f.bvh.skeleton, f.truth_map, f.free_root);
  MOCAP_CHECK(f.truth_joints.size() == f.angle_joints.size());
  for (size_t k = 0; k < f.map.bindings.size(); ++k)
    if (f.map.bindings[k].bound() && f.truth_map.bindings[k].bound())
      f.keypoints.push_back(static_cast<int>(k));
  return f;
}

// The rig's ground truth per frame number (0, 1, ...: the clip is played once), and the true
// channels when the true poses are the input.
std::vector<PosePoints> RigTruth(SyntheticRig* rig, const FileSetup& f, bool keep_channels,
                                 std::vector<std::vector<double>>* channels) {
  std::vector<PosePoints> truth;
  LocalPose local;
  WorldPose world;
  SynthFrame frame;
  while (rig->Next(&frame)) {
    MOCAP_CHECK(frame.frame_number == static_cast<int64_t>(truth.size()));
    LocalPoseFromChannels(f.bvh.skeleton, frame.channels.data(), &local);
    if (keep_channels) channels->push_back(frame.channels);
    truth.emplace_back();
    FillPose(f.bvh.skeleton, f.truth_map, local, f.truth_joints, &world, &truth.back());
    truth.back().keypoints_m = frame.keypoints_m;  // the rig's own truth
  }
  return truth;
}

// The true poses as the bvh source would deliver them, one per frame period.
std::vector<std::unique_ptr<InputEvent>> PoseEvents(std::vector<std::vector<double>> channels,
                                                    int64_t period_ns) {
  std::vector<std::unique_ptr<InputEvent>> events;
  for (size_t t = 0; t < channels.size(); ++t) {
    auto e = std::make_unique<InputEvent>();
    e->kind = InputEvent::Kind::kPose;
    e->frame_number = static_cast<int64_t>(t);
    e->capture_time_ns = e->arrival_ns = static_cast<int64_t>(t) * period_ns;
    e->channels = std::move(channels[t]);
    events.push_back(std::move(e));
  }
  return events;
}

// mocapd's stages for one file, filter method and lookahead; cameras null: the true poses go
// straight into the filter.
ProcessorSetup MakeSetup(const Run& run, const FileSetup& f, const PipelineEvalConfig& config,
                         const Rig* cameras) {
  ProcessorSetup setup;
  setup.skeleton = f.skeleton;
  setup.unit_m = f.map.skeleton_unit_m;
  setup.fps = 1.0 / f.bvh.motion.frame_time_s;
  setup.filter.kind = run.method;
  setup.filter.model = config.model_path;
  setup.filter.lookahead = run.lookahead;
  setup.filter.smoothing_ms = config.smoothing_ms;
  setup.filter.ensemble_sigma_ms = config.ensemble_sigma_ms;
  setup.filter.noise_gate_low_px = config.noise_gate_low_px;
  setup.filter.noise_gate_high_px = config.noise_gate_high_px;
  setup.filter.noise_gate_causal_high_px = config.noise_gate_causal_high_px;
  if (cameras) {
    setup.rig = cameras;
    setup.keypoint_map = &f.map;
  }
  setup.triangulation = config.triangulation;
  setup.ik = config.ik;
  setup.rest_channels = f.rest;
  return setup;
}

// The runs of an evaluation: `none` once, every other method at every lookahead.
std::vector<Run> MakeRuns(const PipelineEvalConfig& config) {
  std::vector<Run> runs;
  for (const std::string& method : config.methods) {
    if (method == "none") {
      runs.push_back({method, 0});
    } else if (method == kZeroPhaseFilterName) {
      runs.push_back({method, -1});  // the whole take, no lookahead
    } else {
      for (int l : config.lookaheads) runs.push_back({method, l});
    }
  }
  return runs;
}

// Runs job(i) for i in [0, n) on `threads` threads; progress(done, i) after each. The first
// job to fail (in index order) throws once all have stopped; after a failure no new job starts.
void RunJobs(int n, int threads, const std::function<void(int)>& job,
             const std::function<void(int, int)>& progress) {
  std::vector<std::exception_ptr> errors(n);
  std::atomic<int> next{0}, done{0};
  std::atomic<bool> failed{false};
  std::mutex progress_mutex;
  auto worker = [&] {
    for (int i = next++; i < n && !failed; i = next++) {
      try {
        job(i);
      } catch (...) {
        errors[i] = std::current_exception();
        failed = true;
      }
      const int d = ++done;
      std::lock_guard<std::mutex> lock(progress_mutex);
      progress(d, i);
    }
  };
  std::vector<std::thread> pool;
  for (int t = 1; t < std::min(std::max(1, threads), n); ++t) pool.emplace_back(worker);
  worker();
  for (std::thread& t : pool) t.join();
  for (const std::exception_ptr& e : errors)
    if (e) std::rethrow_exception(e);
}

// One filter method and lookahead through mocapd's Processor: the estimate per frame number;
// with `ik_motion`, also the output as channels, and with `noise_px` what the filter stage's
// noise gate reads of each frame (GateNoisePx of its reprojection error and views), with
// `joint_confidence` each frame's SubjectPose.joint_confidence (empty where nothing came out).
std::vector<PosePoints> RunPipeline(const std::string& path, const Run& run, const FileSetup& f,
                                    const Shared& shared, const Rig& cameras,
                                    const std::vector<std::unique_ptr<InputEvent>>& events,
                                    size_t frames, Motion* ik_motion,
                                    std::vector<double>* noise_px = nullptr,
                                    std::vector<std::vector<float>>* joint_confidence = nullptr) {
  const PipelineEvalConfig& config = *shared.config;
  const Skeleton& skeleton = *f.skeleton;
  const double unit_m = f.map.skeleton_unit_m;
  const pb::SkeletonDef def =
      SkeletonDefFromSkeleton(skeleton, "actor", unit_m, HumanoidBones(skeleton, {}));
  std::vector<PosePoints> estimate(frames);
  if (noise_px) noise_px->assign(frames, 0.0);
  if (joint_confidence) joint_confidence->assign(frames, {});
  const ProcessorSetup setup =
      MakeSetup(run, f, config, config.truth_poses ? nullptr : &cameras);
  PipelineStatsCollector stats(16);
  LocalPose local;
  WorldPose world;
  // The IK output as channels, each frame's Euler triple chosen as the live IK chooses it:
  // nearest its own previous output (the principal one first). Never from the clip: that
  // would hand the twins a branch the live pipeline does not know.
  int64_t previous_ik = -1;
  auto emit = [&](std::unique_ptr<OutputFrame> out) {
    const pb::Frame& frame = out->frame;
    const int64_t n = frame.frame_number();
    if (n < 0 || n >= static_cast<int64_t>(estimate.size()) || frame.subjects_size() != 1) return;
    const pb::SubjectPose& pose = frame.subjects(0);
    if (pose.tracking() == pb::TRACKING_LOST) return;
    if (!LocalPoseFromWire(skeleton, def, pose, 1.0 / unit_m, &local)) return;
    FillPose(skeleton, f.map, local, f.angle_joints, &world, &estimate[n]);
    if (noise_px) (*noise_px)[n] = GateNoisePx(pose.reprojection_error_px(), pose.views());
    if (joint_confidence)
      (*joint_confidence)[n].assign(pose.joint_confidence().begin(), pose.joint_confidence().end());
    if (ik_motion) {
      ChannelsFromLocalPose(skeleton, local,
                            previous_ik < 0 ? nullptr : ik_motion->frame(static_cast<int>(previous_ik)),
                            ik_motion->frame(static_cast<int>(n)));
      previous_ik = n;
    }
  };
  std::unique_ptr<Processor> processor;
  try {
    processor = std::make_unique<Processor>(
        setup, &stats, [] { return std::make_unique<OutputFrame>(); }, emit);
  } catch (const InputError& e) {
    throw InputError(path, std::string(run.method) + ": " + e.what());
  }
  for (const std::unique_ptr<InputEvent>& e : events) processor->Process(*e, e->arrival_ns);
  processor->Flush();
  return estimate;
}

// An offline method (FilterWholeTake, as `mocap process` filters): the IK output as channels
// through the whole take at once.
std::vector<PosePoints> WholeTakeEstimate(const Run& run, const FileSetup& f,
                                          const PipelineEvalConfig& config,
                                          const std::vector<PosePoints>& ik,
                                          const Motion& ik_motion,
                                          const std::vector<double>& noise_px) {
  std::vector<uint8_t> tracked(ik.size());
  for (size_t t = 0; t < ik.size(); ++t) tracked[t] = ik[t].tracked;
  FilterConfig filter;
  filter.kind = run.method == kModelOfflineMethod ? "model" : run.method;
  filter.model = config.model_path;
  filter.lookahead = std::max(0, run.lookahead);
  filter.noise_gate_low_px = config.noise_gate_low_px;
  filter.noise_gate_high_px = config.noise_gate_high_px;
  filter.noise_gate_causal_high_px = config.noise_gate_causal_high_px;
  const WholeTake whole = FilterWholeTake(filter, *f.skeleton, 1.0 / ik_motion.frame_time_s,
                                          ik_motion.values, tracked, noise_px);
  std::vector<PosePoints> estimate(ik.size());
  LocalPose local;
  WorldPose world;
  const int num_channels = f.skeleton->num_channels();
  for (size_t t = 0; t < ik.size(); ++t) {
    if (!whole.valid[t]) continue;
    LocalPoseFromChannels(*f.skeleton, whole.channels.data() + t * num_channels, &local);
    FillPose(*f.skeleton, f.map, local, f.angle_joints, &world, &estimate[t]);
  }
  return estimate;
}

// `samples`: the IK output's keypoints for PipelineEvalConfig::confidence_bands (when set).
std::vector<Accumulator> EvaluateFile(const std::string& path, const Shared& shared,
                                      int64_t* frames, std::vector<KeypointSample>* samples) {
  const PipelineEvalConfig& config = *shared.config;
  const FileSetup f = PrepareFile(path, shared);
  SyntheticRigConfig rig_config;
  rig_config.ring = config.ring;
  rig_config.cameras = config.cameras;
  rig_config.noise = config.noise;
  if (!config.spikes) rig_config.noise.spike_rate = 0;
  rig_config.seed = config.seed ^ NameHash(path);
  rig_config.loop = false;
  auto make_rig = [&] {
    SynthMotion subject{f.bvh, f.truth_map};
    std::optional<SynthMotion> distractor;
    if (config.spikes) distractor = subject;
    return std::make_unique<SyntheticRig>(std::move(subject), std::move(distractor), rig_config);
  };
  std::unique_ptr<SyntheticRig> rig = make_rig();
  const Rig cameras = rig->rig();
  std::vector<std::vector<double>> truth_channels;  // for truth_poses
  const std::vector<PosePoints> truth =
      RigTruth(rig.get(), f, config.truth_poses, &truth_channels);
  const std::vector<std::unique_ptr<InputEvent>> events =
      config.truth_poses ? PoseEvents(std::move(truth_channels), rig->frame_period_ns())
                         : RigEvents(make_rig());
  *frames = static_cast<int64_t>(truth.size());

  // The IK output (method none), as poses and as channels, run once for the runs that need it.
  std::optional<std::vector<PosePoints>> ik_estimate;
  Motion ik_motion;
  std::vector<double> noise_px;
  std::vector<std::vector<float>> joint_confidence;
  auto ik_output = [&] {
    if (ik_estimate) return;
    ik_motion.frame_time_s = f.bvh.motion.frame_time_s;
    ik_motion.num_frames = static_cast<int>(truth.size());
    ik_motion.num_channels = f.skeleton->num_channels();
    ik_motion.values.assign(truth.size() * static_cast<size_t>(ik_motion.num_channels), 0.0);
    ik_estimate = RunPipeline(path, Run{"none", 0}, f, shared, cameras, events, truth.size(),
                              &ik_motion, &noise_px, &joint_confidence);
  };
  const PerformerDetections detections = config.truth_poses
                                             ? PerformerDetections()
                                             : DetectionsOf(events, truth, cameras, f.keypoints);
  std::vector<Accumulator> results;
  for (const Run& run : shared.runs) {
    std::vector<PosePoints> estimate;
    if (run.method == "none") {
      ik_output();
      estimate = *ik_estimate;
      if (config.confidence_bands > 0) {
        *samples = KeypointSamples(truth, estimate, joint_confidence, f.map, f.keypoints,
                                   1.0 / f.bvh.motion.frame_time_s);
      }
      if (!config.write_ik_dir.empty()) {
        Motion held = ik_motion;
        WriteIkOutput(path, config.write_ik_dir, *f.skeleton, estimate, &held);
      }
    } else if (run.method == kZeroPhaseFilterName || run.method == kModelOfflineMethod) {
      ik_output();
      try {
        estimate = WholeTakeEstimate(run, f, config, *ik_estimate, ik_motion, noise_px);
      } catch (const InputError& e) {
        throw InputError(path, run.method + ": " + e.what());
      }
    } else {
      estimate = RunPipeline(path, run, f, shared, cameras, events, truth.size(), nullptr);
    }
    results.push_back(
        Compare(truth, estimate, f.angle_joints, f.keypoints, config.bad_frame_mm / 1000,
                1.0 / f.bvh.motion.frame_time_s));
    if (!config.truth_poses)
      AddReprojection(estimate, detections, cameras, f.keypoints, &results.back());
  }
  return results;
}

json NoiseJson(const PipelineEvalConfig& c) {
  const SynthNoiseConfig& n = c.noise;
  return {{"cameras", c.ring.num_cameras},
          {"detector", SynthDetectorName(n.detector)},
          {"noise_scale", n.noise_scale},
          {"fps", c.fps},
          {"pixel_sigma_px", n.pixel_sigma_px},
          {"sigma_spread", n.sigma_spread},
          {"confidence_sigma_px", n.confidence_sigma()},
          {"dropout_prob", n.dropout_prob},
          {"swap_prob", n.swap_prob},
          {"spikes", c.spikes},
          {"spike_rate", c.spikes ? n.spike_rate : 0.0},
          {"max_spikes", n.max_spikes},
          {"max_spike_views", n.max_spike_views},
          {"frame_drop_prob", n.frame_drop_prob},
          {"latency_ms", n.latency_ms},
          {"jitter_ms", n.jitter_ms},
          {"seed", c.seed}};
}

}  // namespace

std::vector<std::vector<Eigen::Vector3d>> SlowErrorParts(
    const std::vector<std::vector<Eigen::Vector3d>>& errors, double sigma_frames) {
  const int n = static_cast<int>(errors.size());
  const int radius = static_cast<int>(std::ceil(3 * sigma_frames));
  std::vector<double> weight(static_cast<size_t>(radius) + 1);
  for (int d = 0; d <= radius; ++d)
    weight[d] = std::exp(-0.5 * d * d / (sigma_frames * sigma_frames));
  std::vector<std::vector<Eigen::Vector3d>> slow(errors.size());
  for (int t = 0; t < n; ++t) {
    slow[t].resize(errors[t].size());
    for (size_t k = 0; k < errors[t].size(); ++k) {
      Eigen::Vector3d low = Eigen::Vector3d::Zero();
      double total_weight = 0;
      for (int u = std::max(0, t - radius); u <= std::min(n - 1, t + radius); ++u) {
        if (errors[u].size() != errors[t].size()) continue;  // untracked
        const double w = weight[std::abs(u - t)];
        low += w * errors[u][k];
        total_weight += w;
      }
      slow[t][k] = low / total_weight;
    }
  }
  return slow;
}

double SlowErrorSum(const std::vector<std::vector<Eigen::Vector3d>>& errors, double sigma_frames) {
  double sum = 0;
  for (const std::vector<Eigen::Vector3d>& frame : SlowErrorParts(errors, sigma_frames))
    for (const Eigen::Vector3d& low : frame) sum += low.norm();
  return sum;
}

std::string PipelineEvalReport::ToJson() const {
  json results = json::array();
  for (const PipelineEvalRow& r : rows) {
    results.push_back(
        {{"method", r.method},
         {"lookahead", r.lookahead},
         {"mpjpe_mm", r.metrics.mpjpe_mm},
         {"mpjpe_centred_mm", r.metrics.mpjpe_centred_mm},
         {"slow_error_mm", r.metrics.slow_error_mm},
         {"angle_err_deg", r.metrics.angle_err_deg},
         {"accel_mm", r.metrics.accel_mm},
         {"jitter_mm", r.metrics.jitter_mm},
         {"bad_frame_pct", r.metrics.bad_frame_pct},
         {"tracked_pct", r.metrics.tracked_pct},
         {"reprojection_px",
          r.metrics.reprojection_px ? json(*r.metrics.reprojection_px) : json(nullptr)},
         {"angle_err_per_joint_deg", r.metrics.angle_err_per_joint_deg}});
  }
  const json gate = {config.noise_gate_low_px, config.noise_gate_high_px,
                     config.noise_gate_causal_high_px};
  json j = {{"data", {{"files", files}, {"frames", frames}}},
            {"noise", NoiseJson(config)},
            {"pipeline",
             {{"keypoint_map", config.keypoint_map_path},
              {"model", config.model_path},
              {"model_smoothing_ms", config.smoothing_ms},
              {"model_ensemble_sigma_ms", config.ensemble_sigma_ms},
              {"model_noise_gate_px", gate},
              {"skeleton", config.skeleton_path.empty() ? "each clip's own" : config.skeleton_path},
              {"rest_pose",
               config.rest_pose_path.empty() ? "each clip's first frame" : config.rest_pose_path},
              {"angle_joints", angle_joints},
              {"bad_frame_mm", config.bad_frame_mm},
              {"input", config.truth_poses ? "truth poses (no cameras, no IK)" : "cameras"}}},
            {"results", results}};
  if (!confidence_bands.empty()) {
    json bands = json::array();
    for (const ConfidenceBand& b : confidence_bands) {
      bands.push_back({{"confidence_min", b.confidence_min},
                       {"confidence_max", b.confidence_max},
                       {"keypoints", b.keypoints},
                       {"mpjpe_mm", b.mpjpe_mm},
                       {"slow_error_mm", b.slow_error_mm},
                       {"fast_error_mm", b.fast_error_mm}});
    }
    j["ik_error_by_confidence"] = bands;
  }
  return j.dump(2);
}

PipelineEvalReport EvaluatePipeline(const std::vector<std::string>& files,
                                    const PipelineEvalConfig& config,
                                    const PipelineEvalProgress& progress) {
  if (files.empty()) throw InputError("eval-pipeline", "no files to evaluate");
  config.ring.Check();
  config.noise.Check();
  if (!(config.fps >= 0.0) || !std::isfinite(config.fps))
    throw InputError("eval-pipeline", "fps: must be a finite number >= 0 (0: each clip's rate)");
  Shared shared;
  shared.config = &config;
  shared.runs = MakeRuns(config);
  const bool has_none =
      std::find(config.methods.begin(), config.methods.end(), "none") != config.methods.end();
  if (config.confidence_bands < 0)
    throw InputError("eval-pipeline", "confidence bands: must not be negative (0: none)");
  if (config.confidence_bands > 0 && !has_none)
    throw InputError("eval-pipeline",
                     "the error by confidence is the IK output's: it needs the method none");
  if (!config.write_ik_dir.empty()) {
    if (!has_none) throw InputError("eval-pipeline", "writing the IK output needs the method none");
    std::error_code ec;
    std::filesystem::create_directories(config.write_ik_dir, ec);
    if (!std::filesystem::is_directory(config.write_ik_dir))
      throw InputError(config.write_ik_dir, "cannot create the folder for the IK output");
  }
  if (!config.skeleton_path.empty()) shared.skeleton = WithoutOffsetPositions(ReadBvh(config.skeleton_path)).skeleton;
  if (!config.rest_pose_path.empty()) {
    const Bvh rest = ReadBvhClip(config.rest_pose_path);
    shared.rest_channels.assign(rest.motion.frame(0),
                                rest.motion.frame(0) + rest.motion.num_channels);
  }

  const int n = static_cast<int>(files.size());
  std::vector<std::vector<Accumulator>> per_file(n);
  std::vector<int64_t> frames(n, 0);
  std::vector<std::vector<KeypointSample>> samples(n);
  // The first file that failed, in file order, throws (its error names it).
  RunJobs(
      n, config.threads,
      [&](int i) { per_file[i] = EvaluateFile(files[i], shared, &frames[i], &samples[i]); },
      [&](int done, int i) {
        if (progress) progress(done, n, files[i]);
      });

  PipelineEvalReport report;
  report.files = n;
  report.config = config;
  {
    const Skeleton skeleton = shared.skeleton ? *shared.skeleton : ReadBvhClip(files[0]).skeleton;
    const KeypointMap map = MapFor(config.keypoint_map_path, skeleton, files[0]);
    for (const AngleJoint& a : AngleJoints(skeleton, map, FreeRoot(skeleton)))
      report.angle_joints.push_back(skeleton.name(a.joint) + (a.full ? "" : " (direction)"));
  }
  for (size_t r = 0; r < shared.runs.size(); ++r) {
    Accumulator acc;
    for (int i = 0; i < n; ++i) acc.Add(per_file[i][r]);
    report.rows.push_back({shared.runs[r].method, shared.runs[r].lookahead, acc.Result()});
  }
  for (int64_t f : frames) report.frames += f;
  if (config.confidence_bands > 0) {
    std::vector<KeypointSample> pooled;
    for (std::vector<KeypointSample>& s : samples) {
      pooled.insert(pooled.end(), s.begin(), s.end());
      s = {};
    }
    report.confidence_bands = ConfidenceBands(std::move(pooled), config.confidence_bands);
  }
  return report;
}

namespace {

// One group of performers through one method and lookahead: per rig frame, the subjects the
// pipeline output (keypoints through the pipeline's map), by subject id.
std::vector<std::vector<SubjectSample>> RunPeoplePipeline(
    const Run& run, const FileSetup& f, const Shared& shared, const PeopleEvalConfig& people,
    const Rig& cameras, const std::vector<std::unique_ptr<InputEvent>>& events, size_t frames) {
  const PipelineEvalConfig& config = *shared.config;
  const Skeleton& skeleton = *f.skeleton;
  const double unit_m = f.map.skeleton_unit_m;
  const pb::SkeletonDef def = SkeletonDefFromSkeleton(skeleton, "", unit_m,
                                                      std::vector<std::string>(skeleton.num_joints()));
  ProcessorSetup setup = MakeSetup(run, f, config, &cameras);
  setup.tracking = people.tracking;
  // One more place than performers: a performer whose clip starts over is someone new while
  // the tracker still holds the one who vanished (drop_frames).
  if (setup.tracking.max_subjects <= 1) setup.tracking.max_subjects = people.subjects + 1;
  setup.subject_threads = 1;  // groups run side by side instead
  PipelineStatsCollector stats(16);
  std::vector<std::vector<SubjectSample>> out(frames);
  LocalPose local;
  WorldPose world;
  const std::string& prefix = setup.tracking.name_prefix;
  // Each subject's skeleton as its latest definition has it (bone lengths fitted live).
  std::map<std::string, std::pair<Skeleton, pb::SkeletonDef>> fitted;
  auto emit = [&](std::unique_ptr<OutputFrame> frame) {
    for (const pb::SkeletonDef& d : frame->skeletons) {
      std::vector<Eigen::Vector3d> offsets(skeleton.num_joints());
      for (int j = 0; j < skeleton.num_joints(); ++j) {
        const pb::Vec3& o = d.rest_offsets_m(j);
        offsets[j] = Eigen::Vector3d(o.x(), o.y(), o.z()) / unit_m;
      }
      fitted.insert_or_assign(d.subject(), std::make_pair(skeleton.WithOffsets(offsets), d));
    }
    const int64_t n = frame->frame.frame_number();
    if (n < 0 || n >= static_cast<int64_t>(frames)) return;
    for (const pb::SubjectPose& pose : frame->frame.subjects()) {
      if (pose.tracking() == pb::TRACKING_LOST) continue;
      const auto it = fitted.find(pose.subject());
      const Skeleton& own = it != fitted.end() ? it->second.first : skeleton;
      if (!LocalPoseFromWire(own, it != fitted.end() ? it->second.second : def, pose, 1.0 / unit_m, &local))
        continue;
      ForwardKinematics(own, local, &world);
      SubjectSample sample;
      sample.id = std::stoi(pose.subject().substr(prefix.size()));
      KeypointsFromPose(f.map, world, &sample.keypoints_m);
      out[n].push_back(std::move(sample));
    }
  };
  Processor processor(setup, &stats, [] { return std::make_unique<OutputFrame>(); }, emit);
  for (const std::unique_ptr<InputEvent>& e : events) processor.Process(*e, e->arrival_ns);
  processor.Flush();
  return out;
}

// One group: its rig's truth, then every run. Returns per run the frames to score.
std::vector<std::vector<MultiPersonFrame>> EvaluateGroup(const std::vector<std::string>& paths,
                                                         const Shared& shared,
                                                         const PeopleEvalConfig& people,
                                                         int64_t* frames) {
  const PipelineEvalConfig& config = *shared.config;
  std::vector<FileSetup> setups;
  for (const std::string& path : paths) setups.push_back(PrepareFile(path, shared));
  const FileSetup& first = setups.front();
  SyntheticRigConfig rig_config;
  rig_config.ring = config.ring;
  rig_config.cameras = config.cameras;
  rig_config.noise = config.noise;
  rig_config.people = people.people;
  if (!config.spikes) rig_config.noise.spike_rate = 0;
  uint64_t seed = config.seed;
  for (const std::string& path : paths) seed = seed * 31 + NameHash(path);
  rig_config.seed = seed;
  rig_config.loop = false;
  auto make_rig = [&] {
    std::vector<SynthMotion> performers;
    for (const FileSetup& f : setups) performers.push_back(SynthMotion{f.bvh, f.truth_map});
    std::optional<SynthMotion> distractor;
    if (config.spikes) distractor = SynthMotion{first.bvh, first.truth_map};
    try {
      return std::make_unique<SyntheticRig>(std::move(performers), std::move(distractor),
                                            rig_config);
    } catch (const InputError& e) {
      throw InputError(paths.front(), std::string("group of ") + std::to_string(paths.size()) +
                                          ": " + e.what());
    }
  };
  std::unique_ptr<SyntheticRig> rig = make_rig();
  const Rig cameras = rig->rig();
  // Truth: the observable performers of each frame (the rig stops at its first clip's end).
  // A performer whose clip starts over (the others play from their own start frames) jumps
  // back to where it began: someone else, as far as tracking goes (truth id p + 100 * the
  // times its clip started over).
  std::vector<std::vector<SubjectSample>> truth;
  SynthFrame frame;
  const double rig_dt_s = rig->frame_time_s();
  std::vector<uint8_t> compared(first.map.bindings.size(), 0);  // bound in both maps
  for (int k : first.keypoints) compared[k] = 1;
  while (rig->Next(&frame)) {
    std::vector<SubjectSample>& t = truth.emplace_back();
    for (size_t p = 0; p < frame.people.size(); ++p) {
      if (frame.people[p].views_seen < 2) continue;
      const Motion& m = rig->performer(static_cast<int>(p)).bvh.motion;
      const int64_t clip_frame =
          std::llround(static_cast<double>(frame.frame_number) * rig_dt_s / m.frame_time_s) +
          rig->performer_start_frame(static_cast<int>(p));
      SubjectSample sample;
      sample.id = static_cast<int>(p + 100 * (clip_frame / m.num_frames));
      sample.keypoints_m = frame.people[p].keypoints_m;
      // Keypoints the pipeline's map does not bind are not compared.
      for (size_t k = 0; k < sample.keypoints_m.size(); ++k)
        if (k >= compared.size() || !compared[k])
          sample.keypoints_m[k].setConstant(std::numeric_limits<double>::quiet_NaN());
      t.push_back(std::move(sample));
    }
  }
  *frames = static_cast<int64_t>(truth.size());
  const std::vector<std::unique_ptr<InputEvent>> events = RigEvents(make_rig());
  std::vector<std::vector<MultiPersonFrame>> results;
  for (const Run& run : shared.runs) {
    std::vector<std::vector<SubjectSample>> output =
        RunPeoplePipeline(run, first, shared, people, cameras, events, truth.size());
    std::vector<MultiPersonFrame>& scored = results.emplace_back(truth.size());
    for (size_t n = 0; n < truth.size(); ++n) {
      scored[n].truth = truth[n];
      scored[n].output = std::move(output[n]);
    }
  }
  return results;
}

}  // namespace

std::string PeopleEvalReport::ToJson() const {
  json results = json::array();
  for (const PeopleEvalRow& r : rows) {
    const MultiPersonMetrics& m = r.metrics;
    results.push_back({{"method", r.method},
                       {"lookahead", r.lookahead},
                       {"mpjpe_mm", std::isfinite(m.mpjpe_mm) ? json(m.mpjpe_mm) : json(nullptr)},
                       {"id_switches", m.id_switches},
                       {"missed_pct", m.missed_pct},
                       {"false_pct", m.false_pct},
                       {"mota", std::isfinite(m.mota) ? json(m.mota) : json(nullptr)},
                       {"matched", m.matched},
                       {"truth_subject_frames", m.truth_frames},
                       {"output_subject_frames", m.output_frames}});
  }
  json per_groups = json::array();
  for (const PeopleEvalGroup& g : per_group) {
    json runs = json::array();
    for (size_t r = 0; r < g.runs.size() && r < rows.size(); ++r) {
      const MultiPersonMetrics& m = g.runs[r];
      runs.push_back({{"method", rows[r].method},
                      {"lookahead", rows[r].lookahead},
                      {"id_switches", m.id_switches},
                      {"missed_pct", m.missed_pct},
                      {"false_pct", m.false_pct},
                      {"truth_subject_frames", m.truth_frames}});
    }
    json files = json::array();
    for (const std::string& f : g.files)
      files.push_back(std::filesystem::path(f).filename().string());
    per_groups.push_back({{"files", files}, {"results", runs}});
  }
  json scales = json::array();
  for (double b : people.people.body_scales) scales.push_back(b);
  json j = {{"data", {{"groups", groups}, {"subjects", people.subjects}, {"frames", frames}}},
            {"noise", NoiseJson(config)},
            {"people",
             {{"ghost_rate", people.people.ghost_rate},
              {"body_scales", scales},
              {"spacing_m", people.people.spacing_m},
              {"crossing", people.people.crossing},
              {"occlusion", people.people.occlusion},
              {"gate_m", people.gate_m}}},
            {"results", results},
            {"groups", per_groups}};
  return j.dump(2);
}

PeopleEvalReport EvaluatePeople(const std::vector<std::string>& files,
                                const PipelineEvalConfig& config, const PeopleEvalConfig& people,
                                const PipelineEvalProgress& progress) {
  if (people.subjects < 2) throw InputError("eval-pipeline", "--subjects: at least 2 for several people");
  const int groups = static_cast<int>(files.size()) / people.subjects;
  if (groups < 1)
    throw InputError("eval-pipeline", std::to_string(files.size()) + " files make no group of " +
                                          std::to_string(people.subjects) + " performers");
  config.ring.Check();
  config.noise.Check();
  for (const std::string& m : config.methods)
    if (m == kZeroPhaseFilterName || m == kModelOfflineMethod)
      throw InputError("eval-pipeline", m + ": one performer only (it filters a whole take)");
  people.people.Check();
  people.tracking.Check();
  Shared shared;
  shared.config = &config;
  shared.runs = MakeRuns(config);
  const std::string skeleton_path = config.skeleton_path.empty() ? files[0] : config.skeleton_path;
  shared.skeleton = WithoutOffsetPositions(ReadBvh(skeleton_path)).skeleton;
  if (!config.rest_pose_path.empty()) {
    const Bvh rest = ReadBvhClip(config.rest_pose_path);
    shared.rest_channels.assign(rest.motion.frame(0), rest.motion.frame(0) + rest.motion.num_channels);
  }
  std::vector<std::vector<std::vector<MultiPersonFrame>>> per_group(groups);
  std::vector<int64_t> frames(groups, 0);
  auto group_files = [&](int g) {
    return std::vector<std::string>(files.begin() + g * people.subjects,
                                    files.begin() + (g + 1) * people.subjects);
  };
  RunJobs(
      groups, config.threads,
      [&](int g) { per_group[g] = EvaluateGroup(group_files(g), shared, people, &frames[g]); },
      [&](int done, int g) {
        if (progress) progress(done, groups, files[g * people.subjects]);
      });

  PeopleEvalReport report;
  report.groups = groups;
  report.config = config;
  report.people = people;
  for (int g = 0; g < groups; ++g) {
    PeopleEvalGroup group;
    group.files = group_files(g);
    for (size_t r = 0; r < shared.runs.size(); ++r)
      group.runs.push_back(EvaluateMultiPerson(per_group[g][r], people.gate_m));
    report.per_group.push_back(std::move(group));
  }
  for (size_t r = 0; r < shared.runs.size(); ++r) {
    // Frames of every group in a row; ids of different groups kept apart.
    std::vector<MultiPersonFrame> all;
    for (int g = 0; g < groups; ++g) {
      for (MultiPersonFrame frame : per_group[g][r]) {
        for (SubjectSample& s : frame.truth) s.id += g * 100000;
        for (SubjectSample& s : frame.output) s.id += g * 100000;
        all.push_back(std::move(frame));
      }
    }
    report.rows.push_back({shared.runs[r].method, shared.runs[r].lookahead,
                           EvaluateMultiPerson(all, people.gate_m)});
  }
  for (int64_t f : frames) report.frames += f;
  return report;
}

}  // namespace mocap
