// mocap process: a take recorded by real detectors (OpenPose JSON folders + a calibration),
// offline, through the daemon's stages: triangulation, bone lengths fitted to the performer,
// IK, a temporal filter over the whole take (Butterworth by default; a model's output smoothed
// zero-phase, then gated by the take's reprojection error as in the daemon); out as BVH and
// per-frame keypoints.
#include <CLI/CLI.hpp>
#include <Eigen/Geometry>
#include <algorithm>
#include <cctype>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <map>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "capture/calibration.h"
#include "capture/openpose_json.h"
#include "capture/people_tracker.h"
#include "capture/reprojection.h"
#include "capture/triangulation.h"
#include "denoise/filters.h"
#include "denoise/model.h"
#include "denoise/offline_filter.h"
#include "denoise/streaming_denoiser.h"
#include "ik/bvh.h"
#include "ik/fk.h"
#include "ik/ik_solver.h"
#include "ik/input_error.h"
#include "ik/keypoint_map.h"
#include "service/cli/commands.h"
#include "service/cli/progress.h"
#include "service/config.h"
#include "service/data_paths.h"
#include "service/pipeline/pose_filter.h"

namespace mocap::cli {

std::string SubjectPath(const std::string& path, const std::string& subject) {
  if (subject.empty()) return path;
  const size_t slash = path.find_last_of('/');
  const size_t dot = path.find_last_of('.');
  if (dot == std::string::npos || (slash != std::string::npos && dot < slash))
    return path + "_" + subject;
  return path.substr(0, dot) + "_" + subject + path.substr(dot);
}

void ApplyNoiseGateFlag(const std::vector<double>& px, FilterConfig* filter) {
  if (px.size() < 2 || px.size() > 3)
    throw InputError("--noise-gate", "takes LOW,HIGH or LOW,HIGH,CAUSAL_HIGH");
  FilterConfig gate = *filter;
  gate.noise_gate_low_px = px[0];
  gate.noise_gate_high_px = px[1];
  gate.noise_gate_causal_high_px = px.size() == 3 ? px[2] : px[1];
  if (!gate.NoiseGateValid())
    throw InputError("--noise-gate",
                     "must be 0 <= LOW < HIGH and LOW < CAUSAL_HIGH (with LOW 0, a high end "
                     "of 0: no gate there)");
  *filter = gate;
}

std::vector<double> DefaultNoiseGateFlag() {
  const FilterConfig c;
  return {c.noise_gate_low_px, c.noise_gate_high_px, c.noise_gate_causal_high_px};
}

namespace {

constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

struct ProcessArgs {
  std::string calib, openpose, layout = "HALPE_26", skeleton, map, model;
  // What measures best on the chain's own output with the realistic detector (docs/mocapd.md,
  // *mocap process*): the model, smoothed zero-phase over the take before its noise gate.
  std::string filter = "model";
  std::string world_up = "auto", calib_units = "m";
  double fps = 30;
  double twist_prior = 1e-3;
  int lookahead = -1;  // frames; -1: kOfflineLookaheadS of the take (Lookahead)
  int max_people = 1;  // > 1: association and tracking (capture/people_tracker.h), a BVH each
  // The model's noise gate (FilterConfig::noise_gate_*): low and high end, px (offline the
  // high end with a lookahead).
  std::vector<double> noise_gate_px = {FilterConfig{}.noise_gate_low_px,
                                       FilterConfig{}.noise_gate_high_px};
  std::string out_bvh, out_points;
};

// Which world axis is up, from the triangulated torso: the mean direction from the ankles'
// (else the hips') midpoint to the shoulders' midpoint, snapped to the nearest signed axis.
Eigen::Vector3d EstimateUp(const KeypointLayout& layout,
                           const std::vector<const std::vector<std::vector<Eigen::Vector3d>>*>& takes) {
  auto index = [&](const char* name) { return layout.Find(name); };
  const int ls = index("left_shoulder"), rs = index("right_shoulder");
  int la = index("left_ankle"), ra = index("right_ankle");
  if (la < 0 || ra < 0) la = index("left_hip"), ra = index("right_hip");
  if (ls < 0 || rs < 0 || la < 0 || ra < 0)
    throw InputError("--world-up", "layout " + layout.name +
                                       " has no shoulders and ankles: give --world-up y or z");
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  for (const std::vector<std::vector<Eigen::Vector3d>>* points : takes) {
    for (const std::vector<Eigen::Vector3d>& frame : *points) {
      const Eigen::Vector3d up = 0.5 * (frame[ls] + frame[rs]) - 0.5 * (frame[la] + frame[ra]);
      if (up.allFinite() && up.norm() > 0.2) sum += up.normalized();
    }
  }
  if (sum.norm() == 0)
    throw InputError("--world-up", "no frame shows the shoulders and the ankles: give --world-up");
  Eigen::Index axis;
  sum.cwiseAbs().maxCoeff(&axis);
  Eigen::Vector3d up = Eigen::Vector3d::Zero();
  up[axis] = sum[axis] > 0 ? 1 : -1;
  return up;
}

const char* AxisName(const Eigen::Vector3d& up) {
  static const char* names[] = {"-x", "x", "-y", "y", "-z", "z"};
  for (int a = 0; a < 3; ++a)
    if (up[a] != 0) return names[2 * a + (up[a] > 0)];
  return "?";
}

// A number as a message shows it, to `digits` significant digits: a rate "30", "59.94"; a
// ratio to 3, "2", "1.67".
std::string FormatNumber(double x, int digits = 6) {
  char text[32];
  std::snprintf(text, sizeof text, "%.*g", digits, x);
  return text;
}

// Frames per second since `start`, for the progress line.
double Rate(int done, std::chrono::steady_clock::time_point start) {
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  return s > 0 ? done / s : 0;
}

nlohmann::json PointsJson(const std::vector<Eigen::Vector3d>& points) {
  nlohmann::json out = nlohmann::json::array();
  for (const Eigen::Vector3d& p : points) {
    if (p.allFinite())
      out.push_back({p.x(), p.y(), p.z()});
    else
      out.push_back(nullptr);
  }
  return out;
}

// The take's inputs: calibration, skeleton and keypoint map (the detections are read by
// Triangulate).
struct ProcessInputs {
  Rig rig;
  const KeypointLayout* layout = nullptr;
  Bvh skeleton_file;
  KeypointMap map;
};

ProcessInputs LoadInputs(const ProcessArgs& a) {
  ProcessInputs in;
  CalibrationOptions calibration_options;
  calibration_options.file_unit_m = LengthUnitFromName(a.calib_units);
  in.rig = ReadCalibration(a.calib, calibration_options);
  in.layout = FindKeypointLayout(a.layout);
  if (!in.layout)
    throw InputError("--layout", "unknown layout '" + a.layout + "' (" + KnownKeypointLayouts() + ")");
  std::string skeleton_path = a.skeleton;
  if (skeleton_path.empty()) skeleton_path = BundledDataDir() + "/clips/walk_normal.bvh";
  in.skeleton_file = WithoutOffsetPositions(ReadBvh(skeleton_path));
  std::string map_path = a.map;
  if (map_path.empty()) {
    std::string lower;
    for (char c : in.layout->name)
      if (c != '_') lower += static_cast<char>(std::tolower(c));
    map_path = BundledDataDir() + "/keypoint_maps/bandai_namco_" + lower + ".yaml";
  }
  in.map = LoadKeypointMap(map_path, in.skeleton_file.skeleton);
  if (in.map.layout != in.layout)
    throw InputError(map_path, "keypoint map is for " + in.map.layout->name + ", the take is " +
                                   in.layout->name + " (--layout)");
  return in;
}

// Offline the lookahead costs nothing, so by default the filters get as much of it as any was
// tuned for: 8 frames at 30 fps (the most in models/filters-pipeline.json), the same time at
// another rate (16 frames at 60 fps, 32 at 120).
constexpr double kOfflineLookaheadS = 8.0 / 30.0;

// `longest`: the most the filter can hold (a model: its window less one frame).
int Lookahead(const ProcessArgs& a, int longest) {
  if (a.lookahead >= 0) return a.lookahead;
  return std::min(longest, static_cast<int>(std::lround(kOfflineLookaheadS * a.fps)));
}

// Triangulated keypoints of every frame number from the first to the last (a missing one is
// a gap): NaN and weight 0 where missing.
struct Take {
  std::string subject;  // several people: its name ("subject_1", ...)
  int64_t first = 0, last = 0;
  int num_frames = 0;
  std::vector<std::vector<Eigen::Vector3d>> triangulated;  // per frame, per keypoint
  std::vector<std::vector<double>> weights;
  // Per frame: the mean reprojection error of its keypoints (px), 0 where none, and what the
  // model's noise gate reads of it, as in the daemon (GateNoisePx of it and the frame's views).
  std::vector<double> reprojection_px;
  std::vector<double> gate_px;
  // Per frame and camera: the detection the triangulation took for this person (empty: none),
  // which the fitted keypoints are scored against (FitQuality).
  std::vector<std::vector<std::vector<Keypoint2D>>> detections;
};

// Every frame number from the folders' first to their last through `per_frame`, with the
// frame's views (present[c] false where camera c has no file for it) and a progress line.
template <typename PerFrame>
void ForEachFrameSet(const OpenPoseFolders& folders, const Rig& rig, int64_t first, int num_frames,
                     const char* stage, PerFrame per_frame) {
  FrameSet set;
  set.views.resize(rig.size());
  set.present.assign(rig.size(), 0);
  ProgressBar progress;
  const auto start = std::chrono::steady_clock::now();
  for (int f = 0; f < num_frames; ++f) {
    set.frame_number = first + f;
    set.num_present = 0;
    for (int c = 0; c < rig.size(); ++c) {
      set.present[c] = folders.Read(c, set.frame_number, &set.views[c]);
      if (!set.present[c]) set.views[c].Resize(set.views[c].layout, 0);
      set.num_present += set.present[c];
    }
    per_frame(f, set);
    progress.Update(f + 1, num_frames, Rate(f + 1, start), "frames/s", -1, stage);
  }
  progress.Clear();
}

// An empty take over frames first..last (NaN, weight 0 everywhere).
Take EmptyTake(int64_t first, int64_t last, int num_keypoints) {
  Take take;
  take.first = first;
  take.last = last;
  take.num_frames = static_cast<int>(last - first + 1);
  take.triangulated.assign(take.num_frames,
                           std::vector<Eigen::Vector3d>(num_keypoints, Eigen::Vector3d::Constant(kNaN)));
  take.weights.assign(take.num_frames, std::vector<double>(num_keypoints, 0.0));
  take.reprojection_px.assign(take.num_frames, 0.0);
  take.gate_px.assign(take.num_frames, 0.0);
  take.detections.assign(take.num_frames, {});
  return take;
}

void StoreFrame(const KeypointFrame3D& points3d, const FrameSet& set, int views, int f,
                Take* take) {
  std::vector<std::vector<Keypoint2D>>& seen = take->detections[f];
  seen.assign(set.views.size(), {});
  for (size_t c = 0; c < points3d.person_per_view.size() && c < set.views.size(); ++c) {
    const int person = points3d.person_per_view[c];
    if (person < 0 || person >= set.views[c].num_people) continue;
    const Span<const Keypoint2D> k = set.views[c].person(person);
    seen[c].assign(k.begin(), k.end());
  }
  double reprojection_sum = 0;
  int valid = 0;
  for (size_t k = 0; k < points3d.keypoints.size(); ++k) {
    const Keypoint3D& p = points3d.keypoints[k];
    if (!p.valid()) continue;
    take->triangulated[f][k] = p.position_m;
    take->weights[f][k] = p.confidence;
    reprojection_sum += p.reprojection_error_px;
    ++valid;
  }
  take->reprojection_px[f] = valid ? reprojection_sum / valid : 0.0;
  take->gate_px[f] = GateNoisePx(take->reprojection_px[f], views);
}

// One performer: the triangulator's choice of person per frame. Several (max_people > 1): the
// people tracker's subjects, a take each (in id order), NaN where a subject is not tracked.
std::vector<Take> Triangulate(const std::string& openpose, const Rig& rig,
                              const KeypointLayout& layout, int max_people, double fps) {
  const OpenPoseFolders folders(openpose, rig, layout);
  if (folders.frame_numbers().empty()) throw InputError(openpose, "no keypoint files");
  const int64_t first = folders.frame_numbers().front(), last = folders.frame_numbers().back();
  const int num_frames = static_cast<int>(last - first + 1);
  const int num_keypoints = layout.size();
  Triangulator triangulator(rig, layout);
  if (max_people <= 1) {
    Take take = EmptyTake(first, last, num_keypoints);
    KeypointFrame3D points3d;
    ForEachFrameSet(folders, rig, first, num_frames, "triangulate", [&](int f, const FrameSet& set) {
      if (set.num_present < 2) return;
      triangulator.Triangulate(set, &points3d);
      StoreFrame(points3d, set, set.num_present, f, &take);
    });
    return {std::move(take)};
  }
  PeopleTrackerConfig tracking;
  tracking.max_subjects = max_people;
  PeopleTracker tracker(&triangulator, fps, tracking);
  std::map<int, Take> takes;
  ForEachFrameSet(folders, rig, first, num_frames, "track people", [&](int f, const FrameSet& set) {
    tracker.Update(set);
    for (const TrackedSubject& s : tracker.subjects()) {
      auto [it, added] = takes.try_emplace(s.id);
      if (added) {
        it->second = EmptyTake(first, last, num_keypoints);
        it->second.subject = "subject_" + std::to_string(s.id);
      }
      if (s.seen) StoreFrame(s.keypoints, set, s.views, f, &it->second);
    }
  });
  if (takes.empty())
    throw InputError(openpose, "nobody was seen by two cameras consistently: no subject to write");
  std::vector<Take> out;
  for (auto& [id, take] : takes) out.push_back(std::move(take));
  return out;
}

// The take's keypoints, frame-major, in a frame where the calibration's up is +Y (the
// skeleton's world is Y up).
struct YUpTake {
  Eigen::Vector3d up;  // the calibration world's up axis
  Eigen::Matrix3d yup_from_world;
  std::vector<Eigen::Vector3d> points;  // frame f's keypoints at [f * keypoints, ...)
  std::vector<double> weights;
};

YUpTake ToYUp(const Eigen::Vector3d& up, const KeypointLayout& layout, const Take& take) {
  YUpTake out;
  out.up = up;
  out.yup_from_world =
      Eigen::Quaterniond::FromTwoVectors(out.up, Eigen::Vector3d::UnitY()).toRotationMatrix();
  const int num_keypoints = layout.size();
  out.points.resize(static_cast<size_t>(take.num_frames) * num_keypoints);
  out.weights.resize(out.points.size());
  for (int f = 0; f < take.num_frames; ++f) {
    for (int k = 0; k < num_keypoints; ++k) {
      out.points[f * num_keypoints + k] = out.yup_from_world * take.triangulated[f][k];
      out.weights[f * num_keypoints + k] = take.weights[f][k];
    }
  }
  return out;
}

// The IK output: the skeleton scaled to the performer and its channels, frame by frame.
struct SolvedTake {
  BoneScaleResult scales;
  Skeleton skeleton;
  std::vector<double> channels;          // frame-major
  std::vector<IkStatus> status;          // per frame
  std::vector<uint8_t> ok;               // per frame: a pose was solved (fully or partially)
  std::vector<double> joint_confidence;  // frame-major, per joint (IkSolver::joint_confidence)
  int failures = 0;                      // frames without a pose
  int partial = 0;                       // frames with a partial fit
  int backward = 0;                      // frames solved backward from the first full solve
};

// Frame f's keypoints through the solver into `channels`.
IkStatus SolveFrame(IkSolver& solver, const YUpTake& points, int num_keypoints, int f,
                    Span<double> channels) {
  const size_t offset = static_cast<size_t>(f) * num_keypoints;
  return solver
      .Solve(Span<const Eigen::Vector3d>(points.points.data() + offset, num_keypoints),
             Span<const double>(points.weights.data() + offset, num_keypoints), channels)
      .status;
}

// Frame f's status and the solver's joint confidences of its last solve.
void RecordFrame(const IkSolver& solver, IkStatus status, int f, SolvedTake* out) {
  out->status[f] = status;
  out->ok[f] = IkSolved(status);
  const std::vector<double>& confidence = solver.joint_confidence();
  std::copy(confidence.begin(), confidence.end(),
            out->joint_confidence.begin() + static_cast<size_t>(f) * confidence.size());
}

// Bone lengths of this performer, then IK frame by frame from the file's rest pose. The frames
// before the first full solve (a performer entering the volume: partial fits from the rest
// pose) are solved again backward from it, each from the next one's pose.
SolvedTake SolveTake(const ProcessArgs& a, const ProcessInputs& in, const YUpTake& points,
                     int num_frames) {
  const int num_keypoints = in.layout->size();
  IkOptions ik_options;
  ik_options.twist_prior_weight = a.twist_prior;
  IkSolver solver(in.skeleton_file.skeleton, in.map, ik_options);
  if (in.skeleton_file.motion.num_frames > 0)
    solver.SetReferenceChannels(Span<const double>(in.skeleton_file.motion.frame(0),
                                                   in.skeleton_file.skeleton.num_channels()));
  BoneScaleOptions scale_options;
  scale_options.max_frames = 120;
  SolvedTake out;
  out.scales = solver.CalibrateBoneScales(points.points, points.weights, scale_options);
  if (out.scales.status != IkStatus::kOk)
    std::fprintf(stderr, "process: too few frames track to fit bone lengths; using the skeleton's own\n");
  out.skeleton = solver.ScaledSkeleton();
  const int num_channels = out.skeleton.num_channels();
  const int num_joints = out.skeleton.num_joints();
  out.channels.resize(static_cast<size_t>(num_frames) * num_channels);
  out.status.assign(num_frames, IkStatus::kTooFewKeypoints);
  out.ok.assign(num_frames, 0);
  out.joint_confidence.assign(static_cast<size_t>(num_frames) * num_joints, 0.0);
  auto frame_channels = [&](int f) {
    return Span<double>(out.channels.data() + static_cast<size_t>(f) * num_channels, num_channels);
  };
  ProgressBar progress;
  const auto start = std::chrono::steady_clock::now();
  for (int f = 0; f < num_frames; ++f) {
    RecordFrame(solver, SolveFrame(solver, points, num_keypoints, f, frame_channels(f)), f, &out);
    progress.Update(f + 1, num_frames, Rate(f + 1, start), "frames/s", -1, "ik");
  }
  progress.Clear();

  // Backward from the first full solve to the first frame with any keypoint.
  auto seen = [&](int f) {
    const double* w = points.weights.data() + static_cast<size_t>(f) * num_keypoints;
    return std::any_of(w, w + num_keypoints, [](double x) { return x > 0; });
  };
  int first_seen = 0;
  while (first_seen < num_frames && !seen(first_seen)) ++first_seen;
  int first_full = first_seen;
  while (first_full < num_frames && out.status[first_full] != IkStatus::kOk) ++first_full;
  if (first_full < num_frames && first_full > first_seen) {
    solver.Reset();
    std::vector<double> frame(num_channels);
    SolveFrame(solver, points, num_keypoints, first_full, frame);  // the warm start
    LocalPose pose;
    for (int f = first_full - 1; f >= first_seen; --f) {
      const IkStatus status = SolveFrame(solver, points, num_keypoints, f, frame);
      if (!IkSolved(status)) continue;  // the forward pass's result stays
      // Euler angles nearest the next frame's.
      LocalPoseFromChannels(out.skeleton, frame.data(), &pose);
      ChannelsFromLocalPose(out.skeleton, pose, frame_channels(f + 1).data(),
                            frame_channels(f).data());
      RecordFrame(solver, status, f, &out);
      ++out.backward;
    }
  }
  for (int f = 0; f < num_frames; ++f) {
    out.failures += !out.ok[f];
    out.partial += out.status[f] == IkStatus::kPartial;
  }
  return out;
}

// --model, or the bundled default.
std::string ProcessModelPath(const ProcessArgs& a) {
  return a.model.empty() ? BundledModelsDir() + "/default.pt" : a.model;
}

// The temporal filter's output, over the whole take at once (FilterWholeTake: a model's output
// smoothed zero-phase before its noise gate). A model reads a take at another rate than its
// own with windows of its own time (a 30 fps model on a 120 fps take: windows of the same
// 0.53 s, each sample 4 frames; on a 50 fps take, 1 2/3).
struct FilteredTake {
  std::string kind;
  double frames_per_sample = 1;  // kind "model": take frames per window sample
  int lookahead = 0;             // frames
  std::vector<double> channels;  // frame-major
  std::vector<uint8_t> ok;
};

// `model`: kind model's network (SharedModel of the filter's file, held by the caller so that
// every performer's take shares one); null for the other kinds.
FilteredTake FilterTake(const ProcessArgs& a, const DenoiserModel* model, const Take& take,
                        const SolvedTake& solved) {
  FilterConfig filter;
  filter.kind = a.filter;
  filter.model = ProcessModelPath(a);
  int longest = std::numeric_limits<int>::max();
  ApplyNoiseGateFlag(a.noise_gate_px, &filter);
  if (filter.kind == "model") {
    const ModelInfo& info = model->info();
    const double step = FramesPerSample(a.fps, info.fps);
    if (step == 0)
      throw InputError("--fps", "the model (" + filter.model + ") runs at " +
                                    FormatNumber(kMinFramesPerSample * info.fps) +
                                    " fps and up, not " + FormatNumber(a.fps) +
                                    " fps: use --filter");
    longest = static_cast<int>(std::floor(info.window * step + 1e-9)) - 1;
    if (a.lookahead > longest)
      throw InputError("--lookahead",
                       std::to_string(a.lookahead) + " frames: the model's window (" +
                           std::to_string(info.window) + " samples of " + FormatNumber(step, 3) +
                           " frames) holds at most " + std::to_string(longest));
  }
  filter.lookahead = Lookahead(a, longest);
  WholeTake whole =
      FilterWholeTake(filter, solved.skeleton, a.fps, solved.channels, solved.ok, take.gate_px);
  FilteredTake out;
  out.kind = filter.kind;
  out.lookahead = filter.lookahead;
  out.frames_per_sample = whole.frames_per_sample;
  out.channels = std::move(whole.channels);
  out.ok = std::move(whole.valid);
  return out;
}

// How a take without ground truth is scored (QualityOf, below).
struct FitQuality {
  double reprojection_px = 0;
  double limb_jitter_mm = 0;
};

// One subject's take, processed: everything a BVH and the keypoint file are written from.
struct ProcessedTake {
  const Take* take = nullptr;
  YUpTake points;
  SolvedTake solved;
  FilteredTake filtered;
  FitQuality fit_quality, filtered_quality;  // QualityOf the IK's fit and of the filter's output
};

// Per frame of `p`: the triangulated and the fitted keypoints in the calibration's world, the
// IK's status and its confidence per joint (fitted keypoints null until the subject first
// tracks, then held through IK failures). *fitted_frames counts the frames with fitted ones.
std::vector<nlohmann::json> FramePoints(const ProcessInputs& in, const ProcessedTake& p,
                                        int* fitted_frames) {
  const Take& take = *p.take;
  const int num_keypoints = in.layout->size();
  const int num_channels = p.solved.skeleton.num_channels();
  const int num_joints = p.solved.skeleton.num_joints();
  std::vector<nlohmann::json> frames;
  WorldPose world;
  std::vector<Eigen::Vector3d> fitted;
  bool tracking = false;
  *fitted_frames = 0;
  for (int f = 0; f < take.num_frames; ++f) {
    tracking = tracking || p.solved.ok[f];
    std::vector<Eigen::Vector3d> fitted_world(num_keypoints, Eigen::Vector3d::Constant(kNaN));
    if (tracking) {
      ForwardKinematics(p.solved.skeleton,
                        p.filtered.channels.data() + static_cast<size_t>(f) * num_channels, &world);
      KeypointsFromPose(in.map, world, &fitted);
      for (int k = 0; k < num_keypoints; ++k)
        fitted_world[k] = p.points.yup_from_world.transpose() * fitted[k];
      ++*fitted_frames;
    }
    const double* confidence =
        p.solved.joint_confidence.data() + static_cast<size_t>(f) * num_joints;
    frames.push_back({{"triangulated_m", PointsJson(take.triangulated[f])},
                      {"fitted_m", PointsJson(fitted_world)},
                      {"ik", IkStatusName(p.solved.status[f])},
                      {"joint_confidence", std::vector<double>(confidence, confidence + num_joints)}});
  }
  return frames;
}

// What a take without ground truth is scored by (issue 12's measures of real footage): the
// median pixel distance of the fitted keypoints' projections from the detections the
// triangulation took, and the jitter, the mean |second difference| of the 12 limb keypoints
// (shoulders, elbows, wrists, hips, knees, ankles; mm per frame squared) over the frames whose
// two predecessors have a pose too. Of the take's channels at the frames `ok` marks.
FitQuality QualityOf(const ProcessInputs& in, const ProcessedTake& p,
                     const std::vector<double>& channels, const std::vector<uint8_t>& ok) {
  const Take& take = *p.take;
  const int num_keypoints = in.layout->size();
  const int num_channels = p.solved.skeleton.num_channels();
  std::vector<int> bound, limbs;
  for (int k = 0; k < num_keypoints; ++k)
    if (in.map.bindings[static_cast<size_t>(k)].bound()) bound.push_back(k);
  for (const char* side : {"left_", "right_"}) {
    for (const char* part : {"shoulder", "elbow", "wrist", "hip", "knee", "ankle"}) {
      const int k = in.layout->Find(std::string(side) + part);
      if (k >= 0 && in.map.bindings[static_cast<size_t>(k)].bound()) limbs.push_back(k);
    }
  }
  ReprojectionHistogram reprojection;
  double jitter_m = 0;
  int64_t jitters = 0;
  WorldPose world;
  std::vector<Eigen::Vector3d> fitted;
  std::vector<std::vector<Eigen::Vector3d>> last(2);  // the two frames before, in the world
  std::vector<int> posed_before(2, -10);              // their frame indices
  for (int f = 0; f < take.num_frames; ++f) {
    if (!ok[f]) continue;
    ForwardKinematics(p.solved.skeleton, channels.data() + static_cast<size_t>(f) * num_channels,
                      &world);
    KeypointsFromPose(in.map, world, &fitted);
    std::vector<Eigen::Vector3d> points(num_keypoints, Eigen::Vector3d::Constant(kNaN));
    for (const int k : bound) points[k] = p.points.yup_from_world.transpose() * fitted[k];
    const std::vector<std::vector<Keypoint2D>>& seen = take.detections[f];
    for (size_t c = 0; c < seen.size(); ++c)
      if (!seen[c].empty()) reprojection.Add(in.rig.cameras[c], points, seen[c], bound);
    if (posed_before[1] == f - 1 && posed_before[0] == f - 2) {
      for (const int k : limbs) {
        jitter_m += (points[k] - 2 * last[1][k] + last[0][k]).norm();
        ++jitters;
      }
    }
    last[0] = std::move(last[1]);
    last[1] = std::move(points);
    posed_before = {posed_before[1], f};
  }
  FitQuality q;
  q.reprojection_px = reprojection.Median();
  q.limb_jitter_mm = jitters ? 1000 * jitter_m / static_cast<double>(jitters) : 0.0;
  return q;
}

// The keypoint file. One performer: each frame's fields at its top level. Several: each frame
// lists the subjects tracked in it, {"subject", "triangulated_m", "fitted_m", ...} each.
// Returns, per take, the number of frames with its fitted keypoints.
std::vector<int> WritePoints(const std::string& path, const ProcessArgs& a, const ProcessInputs& in,
                const std::vector<ProcessedTake>& takes) {
  const Take& first = *takes.front().take;
  std::vector<std::vector<nlohmann::json>> per_take;
  std::vector<int> fitted(takes.size());
  for (size_t t = 0; t < takes.size(); ++t) per_take.push_back(FramePoints(in, takes[t], &fitted[t]));
  nlohmann::json frames = nlohmann::json::array();
  for (int f = 0; f < first.num_frames; ++f) {
    nlohmann::json frame = {{"frame", first.first + f}};
    if (a.max_people <= 1) {
      frame.update(per_take[0][f]);
    } else {
      nlohmann::json subjects = nlohmann::json::array();
      for (size_t t = 0; t < takes.size(); ++t) {
        const std::vector<double>& w = takes[t].take->weights[f];
        const bool seen = std::any_of(w.begin(), w.end(), [](double x) { return x > 0; });
        if (!seen) continue;  // not tracked in this frame
        nlohmann::json entry = {{"subject", takes[t].take->subject}};
        entry.update(per_take[t][f]);
        subjects.push_back(std::move(entry));
      }
      frame["subjects"] = std::move(subjects);
    }
    frames.push_back(std::move(frame));
  }
  nlohmann::json joints = nlohmann::json::array();
  const Skeleton& skeleton = takes.front().solved.skeleton;
  for (int j = 0; j < skeleton.num_joints(); ++j) joints.push_back(skeleton.name(j));
  nlohmann::json quality = nlohmann::json::array();
  for (const ProcessedTake& p : takes) {
    quality.push_back({{"subject", p.take->subject.empty() ? "actor" : p.take->subject},
                       {"reprojection_median_px",
                        {{"fit", p.fit_quality.reprojection_px},
                         {"filtered", p.filtered_quality.reprojection_px}}},
                       {"limb_jitter_mm",
                        {{"fit", p.fit_quality.limb_jitter_mm},
                         {"filtered", p.filtered_quality.limb_jitter_mm}}}});
  }
  nlohmann::json doc = {{"fps", a.fps},
                        {"layout", in.layout->name},
                        {"joints", std::move(joints)},
                        {"quality", std::move(quality)},
                        {"frames", std::move(frames)}};
  std::ofstream file(path);
  if (!file) throw InputError(path, "cannot write");
  file << doc.dump() << "\n";
  if (!file) throw InputError(path, "write failed");
  return fitted;
}

void RunProcess(const ProcessArgs& a) {
  const ProcessInputs in = LoadInputs(a);
  // Loaded before the slow work (a bad file fails at once) and once for every performer:
  // FilterTake's PoseFilter finds it by its path.
  const std::shared_ptr<const DenoiserModel> model =
      a.filter == "model" ? SharedModel(ProcessModelPath(a)) : nullptr;
  const std::vector<Take> takes = Triangulate(a.openpose, in.rig, *in.layout, a.max_people, a.fps);
  Eigen::Vector3d up = a.world_up == "z" ? Eigen::Vector3d::UnitZ() : Eigen::Vector3d::UnitY();
  if (a.world_up == "auto") {
    std::vector<const std::vector<std::vector<Eigen::Vector3d>>*> all;
    for (const Take& t : takes) all.push_back(&t.triangulated);
    up = EstimateUp(*in.layout, all);
  }
  std::vector<ProcessedTake> processed(takes.size());
  std::vector<std::string> written;
  for (size_t t = 0; t < takes.size(); ++t) {
    ProcessedTake& p = processed[t];
    const Take& take = takes[t];
    p.take = &take;
    p.points = ToYUp(up, *in.layout, take);
    p.solved = SolveTake(a, in, p.points, take.num_frames);  // bone lengths of this performer
    p.filtered = FilterTake(a, model.get(), take, p.solved);
    p.fit_quality = QualityOf(in, p, p.solved.channels, p.solved.ok);
    p.filtered_quality = QualityOf(in, p, p.filtered.channels, p.filtered.ok);
    // The BVH (Y up, the skeleton's units).
    Motion motion;
    motion.frame_time_s = 1.0 / a.fps;
    motion.num_frames = take.num_frames;
    motion.num_channels = p.solved.skeleton.num_channels();
    motion.values = p.filtered.channels;
    written.push_back(SubjectPath(a.out_bvh, take.subject));
    WriteBvh(written.back(), p.solved.skeleton, motion);
  }
  const std::vector<int> fitted_frames = WritePoints(a.out_points, a, in, processed);
  for (size_t t = 0; t < takes.size(); ++t) {
    const ProcessedTake& p = processed[t];
    const Take& take = takes[t];
    double scale_min = 1, scale_max = 1;
    for (double s : p.solved.scales.bone_scale)
      scale_min = std::min(scale_min, s), scale_max = std::max(scale_max, s);
    const std::string streams = p.filtered.frames_per_sample != 1
                                    ? " (its window samples " +
                                          FormatNumber(p.filtered.frames_per_sample, 3) +
                                          " frames each)"
                                    : "";
    int tracked = 0;
    for (const std::vector<double>& w : take.weights)
      tracked += std::any_of(w.begin(), w.end(), [](double x) { return x > 0; });
    const std::string who =
        take.subject.empty() ? "" : take.subject + " (tracked on " + std::to_string(tracked) + " frames): ";
    double reprojection_sum = 0;
    int measured = 0;
    for (double px : take.reprojection_px)
      if (px > 0) reprojection_sum += px, ++measured;
    // What the gate reads of the take: its error as 8 views would leave it.
    double gate_sum = 0;
    for (double px : take.gate_px)
      if (px > 0) gate_sum += px;
    char gate_reads[64];
    std::snprintf(gate_reads, sizeof gate_reads, " (the take reads %.2f px)",
                  measured ? gate_sum / measured : 0.0);
    const std::string gate = a.filter == "model" && a.noise_gate_px[1] > 0
                                 ? ", noise gate " + FormatNumber(a.noise_gate_px[0]) + ".." +
                                       FormatNumber(a.noise_gate_px[1]) + " px" + gate_reads
                                 : "";
    // The lookahead means something to the filters that stream (the model before its zero-phase
    // pass, the classical ones), nothing to none and the zero-phase Butterworth.
    const std::string lookahead =
        a.filter == "none" || a.filter == kZeroPhaseFilterName
            ? ""
            : ", lookahead " + std::to_string(p.filtered.lookahead) +
                  (a.filter == "model" ? ", then zero-phase over the take" : "");
    std::printf(
        "process: %s%d frames (%lld..%lld) of %d cameras at %g fps; reprojection error %.2f px "
        "(mean); world up %s; bone scales "
        "%.2f..%.2f (fit RMS %.1f mm over %d frames); IK failed on %d frames, partial fits on %d "
        "(%d solved backward from the first full solve); filter %s%s%s%s; fitted "
        "keypoints on %d frames\n",
        who.c_str(), take.num_frames, static_cast<long long>(take.first),
        static_cast<long long>(take.last), in.rig.size(), a.fps,
        measured ? reprojection_sum / measured : 0.0, AxisName(up), scale_min,
        scale_max, 1000 * p.solved.scales.rms_error_m, p.solved.scales.frames_used,
        p.solved.failures, p.solved.partial, p.solved.backward, p.filtered.kind.c_str(),
        lookahead.c_str(), streams.c_str(), gate.c_str(), fitted_frames[t]);
    auto ratio = [](double x, double y) { return y > 0 ? x / y : 0.0; };
    std::printf(
        "process: %sagainst the detections (no ground truth needed): reprojection median %.2f px "
        "filtered, %.2f px the IK's fit (%.3fx); jitter of the 12 limb keypoints %.2f mm/frame^2 "
        "filtered, %.2f the fit (%.3fx)\n",
        take.subject.empty() ? "" : (take.subject + " ").c_str(),
        p.filtered_quality.reprojection_px, p.fit_quality.reprojection_px,
        ratio(p.filtered_quality.reprojection_px, p.fit_quality.reprojection_px),
        p.filtered_quality.limb_jitter_mm, p.fit_quality.limb_jitter_mm,
        ratio(p.filtered_quality.limb_jitter_mm, p.fit_quality.limb_jitter_mm));
  }
  std::string files;
  for (size_t i = 0; i < written.size(); ++i) files += (i ? ", " : "") + written[i];
  std::printf("wrote %s and %s\n", files.c_str(), a.out_points.c_str());
}

}  // namespace

void AddProcessCommands(CLI::App& app) {
  auto args = std::make_shared<ProcessArgs>();
  CLI::App* process = app.add_subcommand(
      "process",
      "Process a recorded take offline through the daemon's stages: OpenPose JSON folders (one "
      "<camera>_json folder per calibration camera) -> triangulation -> bone lengths fitted to the "
      "performer -> IK -> optionally a temporal filter (--filter model: the bundled denoiser). "
      "Writes "
      "the skeleton as BVH "
      "(Y up, the skeleton's units) and, per frame, the triangulated and the fitted keypoints in "
      "the "
      "calibration's world (metres; null where missing). Scores the result without ground truth, "
      "for the IK's fit and the filtered output: the fitted keypoints' reprojection against the "
      "detections (median px) and the 12 limb keypoints' jitter (mm/frame^2)");
  process->add_option("--calib", args->calib, "calibration (Pose2Sim/anipose TOML, OpenCV YAML)")
      ->required();
  process->add_option("--calib-units", args->calib_units, "length unit of the calibration file")
      ->check(CLI::IsMember({"m", "cm", "mm"}))
      ->capture_default_str();
  process->add_option("--openpose", args->openpose, "folder of <camera>_json folders")->required();
  process->add_option("--layout", args->layout, "keypoint layout of the detector")
      ->capture_default_str();
  process->add_option("--fps", args->fps, "the take's frame rate")->capture_default_str();
  process
      ->add_option("--lookahead", args->lookahead,
                   "frames of lookahead of the filter, in frames of the take (default: 0.27 s, "
                   "the most the filters were tuned for: 8 at 30 fps, 16 at 60, 32 at 120; "
                   "offline it costs nothing)")
      ->check(CLI::NonNegativeNumber);
  process
      ->add_option("--filter", args->filter,
                   "temporal filter after the fit: model (the default: the bundled denoiser, or "
                   "--model, at --lookahead, its output then smoothed zero-phase over the take "
                   "before the noise gate; on the synthetic chain's realistic detector less error "
                   "and less jitter than Butterworth at 30 to 120 fps, on 8 and 4 cameras; takes "
                   "of 15 fps and up), butterworth (any frame rate, no libtorch), "
                   "butterworth_zero_phase (forward and backward over the whole take), one_euro, "
                   "savgol, gaussian (all tuned on the chain's output), none (the fit alone)")
      ->capture_default_str();
  process->add_option("--model", args->model, "denoiser model (default: the bundled one)");
  process
      ->add_option("--noise-gate", args->noise_gate_px,
                   "--filter model: LOW,HIGH px of mean reprojection error (over the last second): "
                   "at or below LOW a frame keeps the fit (a clean capture is left alone), at or "
                   "above HIGH it takes the model's output, between them a share (the take is "
                   "the lookahead: filter.noise_gate_high_px); 0,0: no gate")
      ->expected(1, 2)  // one value is refused by ApplyNoiseGateFlag (CLI11 would print "x 2")
      ->type_name("LOW,HIGH")
      ->delimiter(',')
      ->capture_default_str();
  process->add_option(
      "--skeleton", args->skeleton,
      "BVH skeleton to fit (default: the bundled one; its first frame is the rest pose)");
  process->add_option("--map", args->map,
                      "keypoint map (default: the bundled map for --layout)");
  process
      ->add_option("--twist-prior", args->twist_prior,
                   "IK: pull of each bone's free twist toward the skeleton's rest pose (m^2/rad^2)")
      ->capture_default_str();
  process->add_option("--world-up", args->world_up,
                      "the calibration world's up axis: y, z, or auto (from the performer)")
      ->check(CLI::IsMember({"auto", "y", "z"}))
      ->capture_default_str();
  process
      ->add_option("--max-people", args->max_people,
                   "performers to follow: 1 (one, as the daemon does by default) or more, found "
                   "by cross-view association and tracked under stable ids; each gets its own "
                   "bone lengths and its own BVH, OUT_subject_1.bvh, OUT_subject_2.bvh, ...")
      ->check(CLI::Range(1, 64))
      ->capture_default_str();
  process->add_option("--out-bvh", args->out_bvh, "BVH file to write")->required();
  process->add_option("--out-points", args->out_points, "JSON file of keypoints to write")->required();
  process->callback([args] {
    if (args->filter != "model" && args->filter != kZeroPhaseFilterName &&
        !ParseFilterKind(args->filter))
      throw InputError("--filter", "unknown filter '" + args->filter + "'");
    if (args->fps <= 0) throw InputError("--fps", "must be positive");
    FilterConfig gate;
    ApplyNoiseGateFlag(args->noise_gate_px, &gate);
    RunProcess(*args);
  });
}

}  // namespace mocap::cli
