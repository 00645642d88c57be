// mocap ik eval
#include <cstdio>
#include <iostream>
#include <memory>

#include "ik/bvh.h"
#include "ik/ik_eval.h"
#include "ik/ik_solver.h"
#include "ik/input_error.h"
#include "ik/keypoint_map.h"
#include "service/cli/commands.h"

namespace mocap::cli {
namespace {

struct EvalArgs {
  std::vector<std::string> files;
  std::string map;
  double noise_cm = 1.5;
  double missing = 0.0;
  uint32_t seed = 1;
  IkOptions options;
};

int RunEval(const EvalArgs& args) {
  args.options.Check();
  if (args.noise_cm < 0) throw InputError("--noise-cm", "must be >= 0");
  if (args.missing < 0 || args.missing >= 1) throw InputError("--missing", "must be in [0, 1)");
  SyntheticKeypointOptions synthetic;
  synthetic.noise_m = args.noise_cm * 0.01;
  synthetic.missing_fraction = args.missing;
  synthetic.seed = args.seed;
  std::printf(
      "# file frames ok init mpjpe_mean_mm mpjpe_p95_mm mpjpe_max_mm rms_mm "
      "iterations time_median_ms time_p99_ms\n");
  std::vector<double> all_times, all_errors;
  double weighted_error = 0;
  int total_frames = 0, failures = 0;
  for (const std::string& path : args.files) {
    try {
      const Bvh bvh = ReadBvhClip(path);
      const KeypointMap map = LoadKeypointMap(args.map, bvh.skeleton);
      const IkEvaluation e = EvaluateIk(bvh, map, args.options, synthetic);
      std::printf("%s %d %d %d %.2f %.2f %.2f %.2f %.1f %.3f %.3f\n", path.c_str(), e.frames,
                  e.ok_frames, e.initialised_frames, e.mpjpe_mean_m * 1e3, e.mpjpe_p95_m * 1e3,
                  e.mpjpe_max_m * 1e3, e.rms_mean_m * 1e3, e.mean_iterations,
                  Quantile(e.solve_time_s, 0.5) * 1e3, Quantile(e.solve_time_s, 0.99) * 1e3);
      std::fflush(stdout);
      all_times.insert(all_times.end(), e.solve_time_s.begin(), e.solve_time_s.end());
      weighted_error += e.mpjpe_mean_m * e.ok_frames;
      total_frames += e.ok_frames;
    } catch (const InputError& e) {
      std::fflush(stdout);
      std::cerr << e.what() << "\n";
      ++failures;
    }
  }
  if (args.files.size() > 1 && total_frames > 0) {
    std::printf("# all: %d frames, mpjpe_mean_mm %.2f, time_median_ms %.3f, time_p99_ms %.3f\n",
                total_frames, weighted_error / total_frames * 1e3, Quantile(all_times, 0.5) * 1e3,
                Quantile(all_times, 0.99) * 1e3);
  }
  return failures ? 1 : 0;
}

}  // namespace

void AddIkCommands(CLI::App& app) {
  CLI::App* ik = app.add_subcommand("ik", "Inverse kinematics: keypoints to skeleton channels");
  ik->require_subcommand(1);

  auto args = std::make_shared<EvalArgs>();
  CLI::App* eval = ik->add_subcommand(
      "eval",
      "Solve BVH clips from their own synthetic keypoints (FK + keypoint map, Gaussian noise, "
      "random dropouts; fixed seed) played in order, and print per file the mean, 95th "
      "percentile and worst joint error (MPJPE, joints below the free root), the keypoint fit "
      "RMS, Levenberg-Marquardt steps per frame and the solve time per frame (median, p99, one "
      "thread).");
  eval->add_option("files", args->files, "BVH files")->required()->check(CLI::ExistingFile);
  eval->add_option("--map", args->map,
                   "keypoint map (YAML) for the files' skeleton, e.g. "
                   "data/keypoint_maps/bandai_namco_halpe26.yaml")
      ->required()
      ->check(CLI::ExistingFile);
  eval->add_option("--noise-cm", args->noise_cm, "keypoint noise, std per axis, cm")
      ->capture_default_str();
  eval->add_option("--missing", args->missing, "fraction of keypoints dropped at random")
      ->capture_default_str();
  eval->add_option("--seed", args->seed, "random seed")->capture_default_str();
  eval->add_option("--prior-weight", args->options.prior_weight,
                   "pull toward the previous frame, m^2 per rad^2")
      ->capture_default_str();
  eval->add_option("--robust-scale-m", args->options.robust_scale_m,
                   "Huber scale of the keypoint residuals, metres")
      ->capture_default_str();
  eval->add_option("--max-iterations", args->options.max_iterations,
                   "Levenberg-Marquardt steps per tracked frame")
      ->capture_default_str();
  eval->callback([args] { throw CliExit{RunEval(*args)}; });
}

}  // namespace mocap::cli
