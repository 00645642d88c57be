// mocap eval-pipeline: accuracy of the whole camera pipeline on the synthetic rig.
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <thread>

#include "capture/calibration.h"
#include "capture/synthetic_rig.h"
#include "denoise/dataset.h"
#include "denoise/offline_filter.h"
#include "ik/input_error.h"
#include "service/cli/commands.h"
#include "service/cli/progress.h"
#include "service/cli/split_options.h"
#include "service/data_paths.h"
#include "service/eval/pipeline_evaluation.h"

namespace mocap::cli {
namespace {

struct EvalPipelineArgs {
  std::string data, split = "dev", json, model, keypoint_map, rest_pose, skeleton, spikes = "on";
  std::string calibration;
  std::vector<int> lookaheads = {0, 4, 8};
  std::string detector = "realistic";
  std::vector<double> noise_scales = {1.0};
  std::vector<double> fps = {0.0};
  std::vector<std::string> methods = {"none",   "one_euro", "butterworth",
                                      "savgol", "gaussian", "model"};
  int max_files = 0, threads = 1;
  bool per_joint = false;
  std::vector<double> noise_gate_px = DefaultNoiseGateFlag();
  SplitArgs split_by;
  PipelineEvalConfig config;
  PeopleEvalConfig people;  // --subjects > 1
  std::vector<double> body_scales;
  double ghost_rate = 0.02;
  double spacing_m = SynthPeopleConfig{}.spacing_m;
  bool cameras_given = false;
};

// Several people: the CLEAR-MOT table, one row per method and lookahead.
PeopleEvalReport EvaluatePeopleOnce(const std::vector<std::string>& files,
                                    const PipelineEvalConfig& config, const EvalPipelineArgs& a) {
  const auto start = std::chrono::steady_clock::now();
  const PeopleEvalReport report =
      EvaluatePeople(files, config, a.people, [&](int done, int total, const std::string& file) {
        const double elapsed =
            std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
        std::fprintf(stderr, "eval-pipeline: %d/%d groups (%s...), %s elapsed, %s left\n", done,
                     total, std::filesystem::path(file).filename().c_str(),
                     ProgressBar::FormatDuration(elapsed).c_str(),
                     ProgressBar::FormatDuration(elapsed / done * (total - done)).c_str());
      });
  std::printf("%d groups of %d performers, %lld frames; ghost rate %g\n", report.groups,
              a.people.subjects, static_cast<long long>(report.frames), a.people.people.ghost_rate);
  std::printf("%-12s %3s %9s %11s %10s %9s %8s %12s\n", "method", "L", "mpjpe_mm", "id_switches",
              "missed_%", "false_%", "mota", "truth_frames");
  for (const PeopleEvalRow& r : report.rows) {
    const MultiPersonMetrics& m = r.metrics;
    std::printf("%-12s %3d %9.2f %11d %10.3f %9.3f %8.4f %12lld\n", r.method.c_str(), r.lookahead,
                m.mpjpe_mm, m.id_switches, m.missed_pct, m.false_pct, m.mota,
                static_cast<long long>(m.truth_frames));
  }
  // The groups behind the errors, worst first. A group depends only on its files (their names
  // seed the rig), so a folder of just those files (--split all) plays it again.
  for (size_t r = 0; r < report.rows.size(); ++r) {
    std::vector<const PeopleEvalGroup*> bad;
    for (const PeopleEvalGroup& g : report.per_group)
      if (g.runs[r].id_switches > 0 || g.runs[r].missed_pct > 0 || g.runs[r].false_pct > 0)
        bad.push_back(&g);
    if (bad.empty()) continue;
    // CLEAR-MOT's errors, in subject-frames: misses, false positives and switches.
    auto errors = [r](const PeopleEvalGroup* g) {
      const MultiPersonMetrics& m = g->runs[r];
      return m.missed_pct / 100 * m.truth_frames + m.false_pct / 100 * m.output_frames +
             m.id_switches;
    };
    std::stable_sort(bad.begin(), bad.end(),
                     [&](const PeopleEvalGroup* x, const PeopleEvalGroup* y) {
                       return errors(x) > errors(y);
                     });
    std::printf("%s L %d: %zu of %d groups with errors%s\n", report.rows[r].method.c_str(),
                report.rows[r].lookahead, bad.size(), report.groups,
                bad.size() > 5 ? " (the 5 worst; every group in --json)" : "");
    for (size_t i = 0; i < bad.size() && i < 5; ++i) {
      const MultiPersonMetrics& m = bad[i]->runs[r];
      std::string names;
      for (const std::string& f : bad[i]->files)
        names += (names.empty() ? "" : ", ") + std::filesystem::path(f).filename().string();
      std::printf("  id switches %d, missed %.2f %%, false %.2f %%: %s\n", m.id_switches,
                  m.missed_pct, m.false_pct, names.c_str());
    }
  }
  std::fflush(stdout);
  return report;
}

void PrintTable(const PipelineEvalReport& report) {
  std::printf("%-22s %3s %9s %11s %8s %10s %9s %9s %8s %8s %9s\n", "method", "L", "mpjpe_mm",
              "centred_mm", "slow_mm", "angle_deg", "accel_mm", "jitter_mm", "bad_%", "tracked%",
              "reproj_px");
  for (const PipelineEvalRow& r : report.rows) {
    const PipelineMetrics& m = r.metrics;
    char reprojection[32] = "-";
    if (m.reprojection_px)
      std::snprintf(reprojection, sizeof reprojection, "%.2f", *m.reprojection_px);
    std::printf("%-22s %3d %9.2f %11.2f %8.2f %10.2f %9.2f %9.2f %8.2f %8.2f %9s\n",
                r.method.c_str(), r.lookahead, m.mpjpe_mm, m.mpjpe_centred_mm, m.slow_error_mm,
                m.angle_err_deg, m.accel_mm, m.jitter_mm, m.bad_frame_pct, m.tracked_pct,
                reprojection);
  }
}

PipelineEvalReport EvaluateOnce(const std::vector<std::string>& files,
                                const PipelineEvalConfig& config, const EvalPipelineArgs& a) {
  const bool tty = isatty(fileno(stderr)) != 0;
  const auto start = std::chrono::steady_clock::now();
  ProgressBar bar;
  const PipelineEvalReport report =
      EvaluatePipeline(files, config, [&](int done, int total, const std::string& file) {
        const double elapsed =
            std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
        if (tty) {
          bar.Update(done, total, done / std::max(elapsed, 1e-9), "files/s", -1, "eval-pipeline");
        } else {
          std::fprintf(stderr, "eval-pipeline: %d/%d files (%s), %s elapsed, %s left\n", done,
                       total, std::filesystem::path(file).filename().c_str(),
                       ProgressBar::FormatDuration(elapsed).c_str(),
                       ProgressBar::FormatDuration(elapsed / done * (total - done)).c_str());
        }
      });
  bar.Clear();
  const double elapsed =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::printf("%d files, %lld frames, %s; angle error on %zu joints\n", report.files,
              static_cast<long long>(report.frames), ProgressBar::FormatDuration(elapsed).c_str(),
              report.angle_joints.size());
  PrintTable(report);
  if (a.per_joint) {
    std::printf("\nangle error per joint (deg):\n%-24s", "joint");
    for (const PipelineEvalRow& r : report.rows)
      std::printf(" %8s", (r.method.substr(0, 5) + " " + std::to_string(r.lookahead)).c_str());
    std::printf("\n");
    for (size_t i = 0; i < report.angle_joints.size(); ++i) {
      std::printf("%-24s", report.angle_joints[i].c_str());
      for (const PipelineEvalRow& r : report.rows)
        std::printf(" %8.2f", r.metrics.angle_err_per_joint_deg[i]);
      std::printf("\n");
    }
  }
  if (!report.confidence_bands.empty()) {
    std::printf("\nIK output's error by its joint confidence (%zu bands of equal count):\n",
                report.confidence_bands.size());
    std::printf("%-15s %10s %9s %8s %8s\n", "confidence", "keypoints", "mpjpe_mm", "slow_mm",
                "fast_mm");
    for (const ConfidenceBand& b : report.confidence_bands) {
      std::printf("%6.3f - %6.3f %10lld %9.2f %8.2f %8.2f\n", b.confidence_min, b.confidence_max,
                  static_cast<long long>(b.keypoints), b.mpjpe_mm, b.slow_error_mm,
                  b.fast_error_mm);
    }
  }
  return report;
}

int RunEvalPipeline(EvalPipelineArgs a) {
  PipelineEvalConfig& config = a.config;
  if (a.spikes != "on" && a.spikes != "off")
    throw InputError("--spikes", "'" + a.spikes + "' is neither on nor off");
  config.spikes = a.spikes == "on";
  for (const std::string& m : a.methods) {
    if (m != "none" && m != "one_euro" && m != "butterworth" && m != "savgol" && m != "gaussian" &&
        m != "model" && m != kZeroPhaseFilterName && m != kModelOfflineMethod) {
      throw InputError("--methods", "unknown method '" + m +
                                        "' (none, one_euro, butterworth, savgol, gaussian, model, " +
                                        kZeroPhaseFilterName + ", " + kModelOfflineMethod + ")");
    }
    if ((m == kZeroPhaseFilterName || m == kModelOfflineMethod) && a.people.subjects > 1)
      throw InputError("--methods", m + " is for one performer (it filters a whole take)");
  }
  for (int l : a.lookaheads)
    if (l < 0) throw InputError("--lookahead", std::to_string(l) + " is negative");
  const std::optional<SynthDetector> detector = ParseSynthDetector(a.detector);
  if (!detector) throw InputError("--detector", "'" + a.detector + "' is neither white nor realistic");
  config.noise.detector = *detector;
  for (double x : a.noise_scales)
    if (!(x > 0.0) || !std::isfinite(x))
      throw InputError("--noise-scale", std::to_string(x) + ": must be a finite number > 0");
  for (double x : a.fps)
    if (!(x >= 0.0) || !std::isfinite(x))
      throw InputError("--fps", std::to_string(x) + ": must be a finite number >= 0 (0: the clip's)");
  config.methods = a.methods;
  config.lookaheads = a.lookaheads;
  config.threads = a.threads;
  config.model_path = a.model.empty() ? BundledModelsDir() + "/default.pt" : a.model;
  FilterConfig gate;
  ApplyNoiseGateFlag(a.noise_gate_px, &gate);
  config.noise_gate_low_px = gate.noise_gate_low_px;
  config.noise_gate_high_px = gate.noise_gate_high_px;
  config.noise_gate_causal_high_px = gate.noise_gate_causal_high_px;
  config.keypoint_map_path =
      a.keypoint_map.empty() ? BundledDataDir() + "/" + kDefaultSynthKeypointMap : a.keypoint_map;
  config.rest_pose_path = a.rest_pose == "own"  ? ""
                          : a.rest_pose.empty() ? BundledDataDir() + "/" + kDefaultSynthClip
                                                : a.rest_pose;
  config.skeleton_path = a.skeleton;
  a.people.people.body_scales = a.body_scales;
  a.people.people.ghost_rate = a.ghost_rate;
  if (!(a.spacing_m > 0) || !std::isfinite(a.spacing_m))
    throw InputError("--spacing", "must be a positive number of metres");
  a.people.people.spacing_m = a.spacing_m;
  a.people.people.Check();
  std::string calibration_up;  // the calibration world's up axis
  if (!a.calibration.empty()) {
    if (a.cameras_given)
      throw InputError("--cameras",
                       "the calibration's cameras are the rig (no --cameras with "
                       "--calibration)");
    config.cameras = ReadSyntheticRigCalibration(a.calibration, &calibration_up);
    config.ring.num_cameras = config.cameras->size();
  }

  std::optional<Split> split;
  if (a.split != "all") {
    split = ParseSplit(a.split);
    if (!split)
      throw InputError("--split", "unknown split '" + a.split + "' (train, dev, test, all)");
  }
  const SplitScheme scheme = a.split_by.Scheme();
  const std::vector<std::string> files = SplitFiles(a.data, split, a.max_files, scheme);
  std::printf(
      "data: %zu %s files of %s (split by %s); %d cameras%s, %s detector%s, spikes %s, "
      "seed %llu\n",
      files.size(), a.split.c_str(), a.data.c_str(), scheme.Describe().c_str(),
      config.ring.num_cameras, a.calibration.empty() ? "" : (" of " + a.calibration).c_str(),
      a.detector.c_str(),
      *detector == SynthDetector::kWhite
          ? (" (" + std::to_string(config.noise.pixel_sigma_px) + " px)").c_str()
          : "",
      a.spikes.c_str(), static_cast<unsigned long long>(config.seed));
  if (!calibration_up.empty() && calibration_up != "+y") {
    std::printf("calibration: its world is %s up; filmed turned y up, the floor the plane "
                "through its origin\n",
                calibration_up.c_str());
  }
  std::printf(
      "keypoint map: %s\nrest pose: %s\n", config.keypoint_map_path.c_str(),
      config.rest_pose_path.empty() ? "each clip's first frame" : config.rest_pose_path.c_str());
  if (std::find(a.methods.begin(), a.methods.end(), "model") != a.methods.end() ||
      std::find(a.methods.begin(), a.methods.end(), kModelOfflineMethod) != a.methods.end()) {
    std::printf("model: %s", config.model_path.c_str());
    if (config.smoothing_ms > 0)
      std::printf(
          ", streaming output smoothed by a Butterworth with %g ms of lookahead where "
          "the lookahead is 4 times that or more",
          config.smoothing_ms);
    if (config.ensemble_sigma_ms > 0)
      std::printf(", %s each frame blended with its neighbours' (Gaussian, sigma %g ms)",
                  config.smoothing_ms > 0 ? "elsewhere" : "streaming", config.ensemble_sigma_ms);
    if (config.noise_gate_high_px > 0)
      std::printf(", noise gate %g..%g px", config.noise_gate_low_px, config.noise_gate_high_px);
    else
      std::printf(", no noise gate");
    if (config.noise_gate_causal_high_px != config.noise_gate_high_px) {
      if (config.noise_gate_causal_high_px > 0)
        std::printf(" (%g..%g px at L = 0)", config.noise_gate_low_px,
                    config.noise_gate_causal_high_px);
      else
        std::printf(" (none at L = 0)");
    }
    std::printf("\n");
  }
  std::fflush(stdout);

  // One evaluation per (noise scale, rate); a table each, the JSON a list when several.
  nlohmann::json sweep = nlohmann::json::array();
  for (double fps : a.fps) {
    for (double scale : a.noise_scales) {
      config.noise.noise_scale = scale;
      config.fps = fps;
      if (a.fps.size() > 1 || a.noise_scales.size() > 1 || fps > 0 || scale != 1.0) {
        std::printf("\nnoise scale %g, %s\n", scale,
                    fps > 0 ? (std::to_string(fps) + " fps").c_str() : "the clips' rate");
      }
      if (a.people.subjects > 1) {
        sweep.push_back(nlohmann::json::parse(EvaluatePeopleOnce(files, config, a).ToJson()));
        continue;
      }
      const PipelineEvalReport report = EvaluateOnce(files, config, a);
      sweep.push_back(nlohmann::json::parse(report.ToJson()));
    }
  }
  if (!a.json.empty()) {
    std::ofstream out(a.json);
    if (!out) throw InputError(a.json, "cannot write");
    out << (sweep.size() == 1 ? sweep[0] : sweep).dump(2) << "\n";
    if (!out) throw InputError(a.json, "cannot write");
    std::printf("wrote %s\n", a.json.c_str());
  }
  return 0;
}

}  // namespace

void AddEvalPipelineCommands(CLI::App& app) {
  auto a = std::make_shared<EvalPipelineArgs>();
  SynthNoiseConfig& n = a->config.noise;
  n = SynthNoiseConfig::Realistic();
  n.pixel_sigma_px = 2.0;
  CLI::App* eval = app.add_subcommand(
      "eval-pipeline",
      "Run BVH files of a split through the synthetic rig (projection and detector noise) and "
      "mocapd's pipeline (assembly, triangulation, IK, filter stage), once per filter method and "
      "lookahead, against the rig's ground truth: keypoint MPJPE (also with each frame's mean "
      "offset removed: centred, and of the error's part slower than 0.1 s, which no filter "
      "can tell from the motion: slow), joint-angle error, acceleration error, share of bad frames (any keypoint more than --bad-frame-mm off, or "
      "not tracked); prints a table and writes JSON");
  eval->add_option("--data", a->data, "folder of BVH files (30 fps for the bundled model)")
      ->required();
  eval->add_option("--split", a->split,
                   "train, dev, test (as the denoiser's training splits: --split-by) or all")
      ->capture_default_str();
  AddSplitOptions(eval, &a->split_by);
  eval->add_option("--max-files", a->max_files,
                   "at most this many files, spread over the split (0: all)")
      ->capture_default_str();
  CLI::Option* cameras =
      eval->add_option("--cameras", a->config.ring.num_cameras, "cameras on the ring (2..32)")
          ->capture_default_str();
  eval->add_option("--calibration", a->calibration,
                   "film with a calibrated rig's cameras instead of the ring (Pose2Sim TOML, "
                   "or OpenCV YAML/XML by extension): the performers stand around the floor "
                   "point the cameras' axes pass nearest; the world's up is the axis the "
                   "cameras' image up points along (y or z, either sign), the floor the plane "
                   "through its origin")
      ->check(CLI::ExistingFile);
  eval->add_option("--detector", a->detector,
                   "detector model of the rig: realistic (errors scaled to the person's image "
                   "height, drifting, per-camera offsets, gross errors, self-occlusion) or white "
                   "(Gaussian --noise-px)")
      ->capture_default_str();
  eval->add_option("--noise-scale", a->noise_scales,
                   "multiplies every detector error; several (0.5,1,2): one evaluation each")
      ->delimiter(',')
      ->capture_default_str();
  eval->add_option("--fps", a->fps,
                   "the rate the rig films at, each clip resampled to it (slerp); 0: the clip's "
                   "own; several (30,60,120): one evaluation each (the model reads each with "
                   "windows of the time it was trained on)")
      ->delimiter(',')
      ->capture_default_str();
  eval->add_option("--noise-px", n.pixel_sigma_px, "white detector: 2D Gaussian noise (pixels)")
      ->capture_default_str();
  eval->add_option("--spikes", a->spikes,
                   "on: a distractor (the clip half a clip ahead) gives mis-association spikes")
      ->capture_default_str();
  eval->add_option("--spike-rate", n.spike_rate, "a spike starts, per frame (with --spikes on)")
      ->capture_default_str();
  eval->add_option("--dropout", n.dropout_prob, "probability a keypoint is missing in a view")
      ->capture_default_str();
  eval->add_option("--swap-rate", n.swap_prob, "a left/right swap starts, per view and frame")
      ->capture_default_str();
  eval->add_option("--frame-drop", n.frame_drop_prob, "probability a camera drops a frame")
      ->capture_default_str();
  eval->add_option("--seed", a->config.seed, "master seed (mixed with each file's name)")
      ->capture_default_str();
  eval->add_option("--lookahead", a->lookaheads, "lookaheads of the filters and the model")
      ->delimiter(',')
      ->capture_default_str();
  eval->add_option("--methods", a->methods,
                   "none (IK output; runs once), one_euro, butterworth, savgol, gaussian (the "
                   "parameters tuned on the chain, models/filters-pipeline.json), model, "
                   "and, offline over the whole take as mocap process filters (one performer): "
                   "butterworth_zero_phase (runs once, L -1), model_offline (the model, its "
                   "output smoothed zero-phase before the noise gate)")
      ->delimiter(',')
      ->capture_default_str();
  eval->add_option("--model", a->model, "model file (default: the bundled models/default.pt)");
  eval->add_option("--smoothing-ms", a->config.smoothing_ms,
                   "method model: the network's output through the chain-tuned Butterworth with "
                   "MS of lookahead, taken from the lookahead where that is at least 4 times MS "
                   "(filter.smoothing_ms; 0: none)")
      ->check(CLI::Range(0.0, 1000.0))
      ->capture_default_str();
  eval->add_option("--ensemble-sigma-ms", a->config.ensemble_sigma_ms,
                   "method model, where --smoothing-ms is off: each frame the network gives "
                   "blended with its neighbours' inside the lookahead, a Gaussian of MS, out to "
                   "two sigmas (filter.ensemble_sigma_ms; 0: none)")
      ->check(CLI::Range(0.0, 1000.0))
      ->capture_default_str();
  eval->add_option("--noise-gate", a->noise_gate_px,
                   "method model: LOW,HIGH[,CAUSAL_HIGH] px of the mean reprojection error over "
                   "the last second (filter.noise_gate_low_px, _high_px, _causal_high_px): at or "
                   "below LOW a frame keeps the IK output, at or above HIGH (CAUSAL_HIGH at "
                   "L = 0; HIGH where not given) it takes the model's, between them a share; "
                   "0,0: no gate")
      ->expected(1, 3)  // one value is refused by ApplyNoiseGateFlag (CLI11 would print "x 2")
      ->type_name("LOW,HIGH[,CAUSAL_HIGH]")
      ->delimiter(',')
      ->capture_default_str();
  eval->add_option("--keypoint-map", a->keypoint_map,
                   "keypoint map for the files' skeleton (default: the bundled HALPE_26 map)");
  eval->add_option("--rest-pose", a->rest_pose,
                   "BVH whose first frame is the IK's rest pose (default: the bundled "
                   "clips/walk_normal.bvh, as mocapd); own: each clip's first frame");
  eval->add_option("--skeleton", a->skeleton,
                   "BVH whose skeleton the pipeline solves on (default: each clip's own)");
  eval->add_option("--bad-frame-mm", a->config.bad_frame_mm,
                   "a frame is bad when any keypoint is farther off than this")
      ->capture_default_str();
  eval->add_option("--threads", a->threads, "files (or groups) evaluated side by side")
      ->capture_default_str();
  eval->add_option("--subjects", a->people.subjects,
                   "performers per rig: 1 (each file alone, the accuracy table) or more: the files "
                   "taken that many at a time, each group one rig of performers placed apart with "
                   "crossing paths, hiding each other, through the pipeline with tracking.max_subjects "
                   "set to it; prints CLEAR-MOT figures (mpjpe over matched subject-frames, identity "
                   "switches, missed and false %, MOTA)")
      ->check(CLI::Range(1, 16))
      ->default_val(1)
      ->capture_default_str();
  eval->add_option("--ghost-rate", a->ghost_rate,
                   "with --subjects > 1: a ghost detection (nobody) per view and frame")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  eval->add_option("--spacing", a->spacing_m,
                   "with --subjects > 1: metres between neighbouring performers' places (on a "
                   "circle around the volume's centre; smaller: a crowd)")
      ->capture_default_str();
  eval->add_option("--body-scales", a->body_scales,
                   "with --subjects > 1: body scale per performer, cycled (default: all 1, the "
                   "pipeline's skeleton)");
  eval->add_flag("--truth-poses", a->config.truth_poses,
                 "diagnostic: feed the true poses straight into the filter stage (no cameras, "
                 "triangulation or IK): what each filter does to a perfect input");
  eval->add_flag("--per-joint", a->per_joint, "also print the angle error of every joint");
  eval->add_option("--by-confidence", a->config.confidence_bands,
                   "diagnostic: also print the IK output's error (needs method none) by the "
                   "confidence the pipeline gives each keypoint's joint (detections, views and "
                   "IK), the keypoints of all files cut into N bands of equal count")
      ->check(CLI::Range(0, 100))
      ->capture_default_str();
  eval->add_option("--json", a->json, "write the results as JSON");
  eval->add_option("--write-ik", a->config.write_ik_dir,
                   "also write each file's IK output (before any filter; needs method none) as "
                   "BVH of the same name in this folder: training input for `mocap train "
                   "--pipeline-data`");
  eval->callback([a, cameras] {
    a->cameras_given = cameras->count() > 0;
    throw CliExit{RunEvalPipeline(*a)};
  });
}

}  // namespace mocap::cli
