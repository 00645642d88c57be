// Subcommand groups of the `mocap` command line. Each Add*Commands registers its
// subcommands on `app`; a subcommand's callback throws CliExit to end with a status.
#pragma once

#include <CLI/CLI.hpp>
#include <stdexcept>
#include <string>
#include <vector>

namespace mocap {
struct FilterConfig;
}

namespace mocap::cli {

// Ends the program with `status` after the subcommand printed what it had to say.
struct CliExit {
  int status;
};

// "take.bvh" -> "take_subject_1.bvh" (one file per subject), or the path itself (no subject).
std::string SubjectPath(const std::string& path, const std::string& subject);

// The model's noise gate as --noise-gate LOW,HIGH[,CAUSAL_HIGH] gives it (mocap process,
// eval-pipeline) into `filter`'s noise_gate_low_px, _high_px and _causal_high_px (HIGH where
// CAUSAL_HIGH is not given: one high end at every lookahead); throws InputError naming the
// flag unless 0 <= LOW < HIGH or both are 0, for each high end (FilterConfig::NoiseGateValid).
void ApplyNoiseGateFlag(const std::vector<double>& px, FilterConfig* filter);

// The flag's default: the config's ends, low, high, causal high.
std::vector<double> DefaultNoiseGateFlag();

void AddBvhCommands(CLI::App& app);
void AddClientCommands(CLI::App& app);
void AddReplayCommands(CLI::App& app);
void AddCalibCommands(CLI::App& app);
// train, eval-denoise, tune-filters, denoise, model info (service/cli/denoise_commands.cc).
void AddDenoiseCommands(CLI::App& app);
// process: a recorded take (OpenPose folders + calibration) offline (process_commands.cc).
void AddProcessCommands(CLI::App& app);
void AddSessionCommands(CLI::App& app);
void AddSynthCommands(CLI::App& app);
void AddIkCommands(CLI::App& app);
// eval-pipeline (service/cli/eval_pipeline_commands.cc).
void AddEvalPipelineCommands(CLI::App& app);
// bench: the pipeline's speed, latency and memory on a synthetic session.
void AddBenchCommands(CLI::App& app);

}  // namespace mocap::cli
