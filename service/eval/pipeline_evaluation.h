// Accuracy of the whole camera pipeline against ground truth (`mocap eval-pipeline`): each
// BVH file through the synthetic rig (FK -> keypoint map -> projection -> detector noise),
// then through service/Processor exactly as mocapd runs it (assembly -> triangulation -> IK
// -> filter stage), once per filter method and lookahead, each output frame compared with the
// rig's truth for the same frame number.
//
// Metrics, over the frames the pipeline tracked (a lost or missing frame counts as bad):
//  - mpjpe_mm: mean distance of the bound keypoints, each skeleton's keypoints through the
//    keypoint map bound to it; mpjpe_centred_mm the same with each frame's mean offset
//    removed (the pose without its place: a lagging root translation does not count);
//  - slow_error_mm: the same mean distance of the error's slow part, the error sequence of each
//    keypoint low-passed by a zero-phase Gaussian of kSlowErrorSigmaS. A temporal filter
//    that does not know the motion cannot take it away: it is as slow as the motion itself
//    (a detector's drift and per-camera offsets). For the IK output it is the floor of what
//    filtering alone can reach;
//  - angle_err_deg: mean geodesic angle between the estimated and true rotation of every joint
//    the keypoints constrain (rotation channels, moves a bound keypoint, at or below the IK's
//    free root); local rotations, the free root's in the world;
//  - accel_mm: mean |second difference| error of the keypoints, mm/frame^2 (three consecutive
//    tracked frames);
//  - jitter_mm: mean |second difference| of the output's keypoints, mm/frame^2, over the same
//    frames: what one can measure without ground truth (on a real take, too);
//  - bad_frame_pct: share of the truth frames with any keypoint more than bad_frame_mm off,
//    or not tracked.
#pragma once

#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include <Eigen/Core>

#include "capture/synthetic_rig.h"
#include "service/eval/multi_person_metrics.h"
#include "service/config.h"

namespace mocap {

// Time scale of slow_error_mm: 0.1 s, 3 frames at 30 fps; a filter with 4 frames of
// lookahead at 30 fps averages over about that.
constexpr double kSlowErrorSigmaS = 0.1;

// errors: per frame, each keypoint's error (estimate - truth, any unit), empty where the frame
// was not tracked. Returns the sum over the tracked frames and keypoints of |the keypoint's
// error sequence low-passed by a zero-phase Gaussian of sigma_frames (> 0)|, truncated at
// 3 sigma and renormalised over the tracked neighbours: the slow part of the error.
double SlowErrorSum(const std::vector<std::vector<Eigen::Vector3d>>& errors, double sigma_frames);
// The slow part itself, in the shape of `errors` (each keypoint's low-passed error per frame).
std::vector<std::vector<Eigen::Vector3d>> SlowErrorParts(
    const std::vector<std::vector<Eigen::Vector3d>>& errors, double sigma_frames);

// The offline methods, each the IK output (method none) filtered over the whole take at once as
// `mocap process` filters it (service/pipeline/pose_filter.h, FilterWholeTake):
// kZeroPhaseFilterName ("butterworth_zero_phase", denoise/offline_filter.h; run once, reported
// at lookahead -1) and this one, the model at each lookahead, its output smoothed zero-phase
// before its noise gate (`mocap process --filter model`).
inline constexpr char kModelOfflineMethod[] = "model_offline";

struct PipelineEvalConfig {
  RingRigConfig ring;
  std::optional<Rig> cameras;  // a calibrated rig's instead of the ring (SyntheticRigConfig)
  SynthNoiseConfig noise;  // spike_rate is used only with `spikes`
  bool spikes = true;      // a distractor (the clip itself, half a clip ahead) gives spikes
  uint64_t seed = 1;       // each file's rig: seed mixed with the file's base name
  // The rate the rig films at: each clip resampled to it first (ik/resample.h); 0: the clip's.
  double fps = 0;
  // Filter methods: none, one_euro, butterworth, savgol, gaussian, model, and the offline
  // butterworth_zero_phase and model_offline (above). `none` runs once (lookahead 0: it delays
  // nothing), butterworth_zero_phase once (lookahead -1), the others at every lookahead.
  std::vector<std::string> methods = {"none",   "one_euro", "butterworth",
                                      "savgol", "gaussian", "model"};
  std::vector<int> lookaheads = {0, 4, 8};
  std::string model_path;                             // kind model
  double smoothing_ms = FilterConfig{}.smoothing_ms;  // kind model: FilterConfig::smoothing_ms
  double ensemble_sigma_ms = FilterConfig{}.ensemble_sigma_ms;  // FilterConfig::ensemble_sigma_ms
  // kind model (and model_offline): FilterConfig::noise_gate_low_px / high_px /
  // causal_high_px.
  double noise_gate_low_px = FilterConfig{}.noise_gate_low_px;
  double noise_gate_high_px = FilterConfig{}.noise_gate_high_px;
  double noise_gate_causal_high_px = FilterConfig{}.noise_gate_causal_high_px;
  std::string keypoint_map_path;  // for every file's skeleton
  // The IK's rest pose: the first frame of this BVH file (what mocapd takes from skeleton.bvh);
  // "": the clip's own first frame.
  std::string rest_pose_path;
  // The skeleton the pipeline solves on; "": each clip's own (its bone lengths known).
  std::string skeleton_path;
  TriangulationConfig triangulation;
  IkConfig ik;
  double bad_frame_mm = 100.0;
  // Diagnostic: the true poses go straight into the filter stage (mocapd's bvh source path),
  // no cameras, triangulation or IK: what each filter does to a perfect input.
  bool truth_poses = false;
  int threads = 1;  // files evaluated side by side
  // Also write each file's pipeline output before any filter (method none, which must be among
  // `methods`) as a BVH file of the same name in this folder: the noisy half of training pairs
  // for `mocap train --pipeline-data` (the clip itself is the clean half). Frames the IK lost
  // hold the last tracked pose (the first ones the first tracked pose).
  std::string write_ik_dir;
  // Diagnostic: also measure the IK output's error (method none, which must be among `methods`)
  // by the confidence the pipeline gives each keypoint (SubjectPose.joint_confidence of the
  // joint it is bound to: its detections' confidence and views through the triangulation,
  // times the IK's), the keypoints of every file pooled and cut into this many bands of equal
  // count; 0: not measured. Whether the error a filter is left with can be told from what the
  // stages before it know.
  int confidence_bands = 0;
};

// One band of PipelineEvalConfig::confidence_bands: the keypoints whose confidence lies in
// [confidence_min, confidence_max], their mean error and its slow and fast parts (the error
// less its slow part: what a temporal filter can act on).
struct ConfidenceBand {
  double confidence_min = 0, confidence_max = 0;
  int64_t keypoints = 0;
  double mpjpe_mm = 0, slow_error_mm = 0, fast_error_mm = 0;
};

struct PipelineMetrics {
  double mpjpe_mm = 0, angle_err_deg = 0, accel_mm = 0, bad_frame_pct = 0;
  double jitter_mm = 0;  // mean |second difference| of the output keypoints (no truth needed)
  double mpjpe_centred_mm = 0;  // with each frame's mean keypoint offset removed (pose alone)
  double slow_error_mm = 0;     // the error's part slower than kSlowErrorSigmaS (see above)
  double tracked_pct = 0;       // truth frames the pipeline output a tracked pose for
  // Median pixel distance, over every tracked frame, camera and keypoint the performer's
  // detection holds, between the output keypoint's projection and that detection: how far the
  // output moved from what the cameras saw, the one accuracy figure real footage without
  // ground truth has (issue 12's "reprojection"). Not measured (nullopt) without cameras.
  std::optional<double> reprojection_px;
  int64_t frames = 0;           // truth frames
  std::vector<double> angle_err_per_joint_deg;  // per angle joint (the report's angle_joints)
};

struct PipelineEvalRow {
  std::string method;
  int lookahead = 0;
  PipelineMetrics metrics;
};

struct PipelineEvalReport {
  int files = 0;
  int64_t frames = 0;
  PipelineEvalConfig config;
  std::vector<std::string> angle_joints;  // the joints angle_err_deg is measured on
  std::vector<PipelineEvalRow> rows;
  std::vector<ConfidenceBand> confidence_bands;  // lowest confidence first; empty: not measured
  // {"data": {"files", "frames"}, "noise": {...}, "results": [...]}: the shape of
  // `mocap eval-denoise --json`.
  std::string ToJson() const;
};

// Several people (`mocap eval-pipeline --subjects N`): the files taken N at a time, each group
// one rig of N performers (capture/synthetic_rig.h: placed apart, crossing paths, people
// hiding each other, ghost detections, shuffled detections), through mocapd's Processor with
// tracking.max_subjects = N, per method and lookahead. Metrics (service/eval/
// multi_person_metrics.h) over every frame of every group: the truth is the performers seen
// by at least two cameras that frame (observable); the output every subject not lost.
struct PeopleEvalConfig {
  int subjects = 4;
  SynthPeopleConfig people;  // ghost_rate, body_scales, spacing, ...
  TrackingConfig tracking;   // max_subjects 1 (the default): subjects + 1
  double gate_m = 0.5;       // truth-output matching gate
};

struct PeopleEvalRow {
  std::string method;
  int lookahead = 0;
  MultiPersonMetrics metrics;
};

// One group of performers (one rig) alone: its files, and per run (as PeopleEvalReport::rows)
// its own figures, so that the groups behind a switch or a miss can be found and replayed.
struct PeopleEvalGroup {
  std::vector<std::string> files;
  std::vector<MultiPersonMetrics> runs;
};

struct PeopleEvalReport {
  int groups = 0;
  int64_t frames = 0;  // rig frames over all groups
  PipelineEvalConfig config;
  PeopleEvalConfig people;
  std::vector<PeopleEvalRow> rows;
  std::vector<PeopleEvalGroup> per_group;
  std::string ToJson() const;
};

// (files done, files total, name of the file just done).
using PipelineEvalProgress = std::function<void(int, int, const std::string&)>;

// Evaluates every file (BVH, 30 fps for the bundled model). Throws InputError naming the file
// when it cannot be read, does not fit the keypoint map, the skeleton or the rest pose, or a
// filter cannot be built for it.
PipelineEvalReport EvaluatePipeline(const std::vector<std::string>& files,
                                    const PipelineEvalConfig& config,
                                    const PipelineEvalProgress& progress = nullptr);

// Several people: files.size() / people.subjects groups (the rest left out; at least one
// group). `config` gives the rig, noise, methods, lookaheads, map and IK as for one person
// (spikes: the distractor is the group's first clip; truth_poses and write_ik_dir are not
// used). The pipeline solves every subject on the first file's skeleton (or --skeleton).
// Progress counts groups (the name: the group's first file).
PeopleEvalReport EvaluatePeople(const std::vector<std::string>& files,
                                const PipelineEvalConfig& config, const PeopleEvalConfig& people,
                                const PipelineEvalProgress& progress = nullptr);

}  // namespace mocap
