// mocap train | eval-denoise | tune-filters | denoise | model info
#include <cmath>
#include <cstdio>
#include <iostream>
#include <memory>
#include <thread>

#include <filesystem>
#include <fstream>

#include "denoise/dataset.h"
#include "denoise/evaluation.h"
#include "denoise/model.h"
#include "denoise/streaming_denoiser.h"
#include "denoise/trainer.h"
#include "ik/bvh.h"
#include "ik/input_error.h"
#include <nlohmann/json.hpp>
#include "service/cli/commands.h"
#include "service/cli/progress.h"
#include "service/cli/split_options.h"
#include "service/data_paths.h"

namespace mocap::cli {
namespace {

int DefaultThreads() { return std::max(1, static_cast<int>(std::thread::hardware_concurrency())); }

// "mocap <sub> --key value ..." from the options the user set (for the model's record).
std::string CommandLine(const CLI::App& sub) {
  std::string line = "mocap " + sub.get_name();
  for (const CLI::Option* opt : sub.get_options()) {
    if (opt->count() == 0 || opt->get_name() == "--help") continue;
    line += " " + opt->get_name();
    if (opt->get_type_size() != 0) {
      std::string value;
      for (const std::string& r : opt->results()) value += (value.empty() ? "" : ",") + r;
      line += " " + (value.find(' ') != std::string::npos ? "'" + value + "'" : value);
    }
  }
  return line;
}

NoiseConfig NoiseFromFlags(const std::string& preset, const std::string& random_kind,
                           double sigma_max, bool spike_top_joint) {
  auto noise = NoiseConfig::FromPreset(preset);
  if (!noise)
    throw InputError("--noise", "unknown noise '" + preset + "' (paper, random, spikes, none)");
  if (noise->random != RandomNoiseKind::kNone) {
    auto kind = ParseRandomNoise(random_kind);
    if (!kind || *kind == RandomNoiseKind::kNone) {
      throw InputError("--random-noise",
                       "unknown random noise '" + random_kind + "' (corrected, naive)");
    }
    noise->random = *kind;
  }
  noise->sigma_max_deg = sigma_max;
  noise->spike_top_joint = spike_top_joint;
  noise->Check();
  return *noise;
}

void PrintLoad(int done, int total, ProgressBar* bar, const std::string& what) {
  bar->Update(done, total, done, "files", -1, "loading " + what);
  if (done == total) bar->Clear();
}

struct TrainArgs {
  std::string data, out, log, checkpoint, arch = "unet1d", representation = "euler-unwrapped",
                                          loss = "deriv";
  std::string noise = "paper", random_noise = "corrected", data_license, input = "relative";
  std::vector<int> widths, blocks, loss_lookaheads;
  int window = 16, epochs = 50, samples_per_epoch = 200000, batch = 512, threads = DefaultThreads();
  int val_windows = 4096, patience = 0, lr_plateau = 0, max_files = 0, max_dev_files = 0;
  double lr = 1e-3, alpha = 1.0 / 900.0, beta = 1.0 / 810000.0, sigma_max = 10.0;
  double startup_prob = 0.1, gap_prob = 0.1, pipeline_prob = 0.5, max_correction_deg = 0.0;
  double position_weight = 0.0;
  std::vector<double> speed_augment = {1.0, 1.0};
  float base_sigma = 0.0f;
  std::string val_split = "dev", loss_weights = "uniform", select_by = "angle";
  std::vector<std::string> pipeline_data;
  std::string init;
  uint64_t seed = 1;
  bool resume = false, spike_top_joint = false;
  SplitArgs split;
};

int RunTrain(const TrainArgs& a, const std::string& command) {
  TrainConfig config;
  const auto arch = ParseArch(a.arch);
  if (!arch) throw InputError("--arch", "unknown architecture '" + a.arch + "' (unet1d, resnet50)");
  config.net = NetConfig::Default(*arch);
  if (!a.widths.empty()) config.net.widths = a.widths;
  if (!a.blocks.empty()) config.net.blocks = a.blocks;
  const auto rep = ParseRepresentation(a.representation);
  if (!rep)
    throw InputError("--representation",
                     "unknown '" + a.representation + "' (euler, euler-unwrapped, rot6d)");
  config.representation = *rep;
  if (a.input != "relative" && a.input != "relative-only" && a.input != "absolute") {
    throw InputError("--input",
                     "unknown input '" + a.input + "' (relative, relative-only, absolute)");
  }
  config.relative_input = a.input != "absolute";
  config.pose_context = a.input == "relative";
  config.max_correction_deg = a.max_correction_deg;
  config.windows.window = a.window;
  config.windows.noise = NoiseFromFlags(a.noise, a.random_noise, a.sigma_max, a.spike_top_joint);
  config.windows.startup_prob = a.startup_prob;
  config.windows.gap_prob = a.gap_prob;
  config.windows.pipeline_prob = a.pipeline_prob;
  if (a.speed_augment.size() != 2)
    throw InputError("--speed-augment", "takes MIN,MAX (1,1: off), e.g. 0.8,1.25");
  config.windows.speed_min = a.speed_augment[0];
  config.windows.speed_max = a.speed_augment[1];
  if (a.loss != "deriv" && a.loss != "mse")
    throw InputError("--loss", "unknown loss '" + a.loss + "' (deriv, mse)");
  config.loss_name = a.loss;
  if (a.loss_weights != "uniform" && a.loss_weights != "reach")
    throw InputError("--loss-weights", "unknown '" + a.loss_weights + "' (uniform, reach)");
  config.weight_by_reach = a.loss_weights == "reach";
  config.position_weight = a.position_weight;
  config.loss_lookaheads = a.loss_lookaheads;
  config.base_sigma_frames = a.base_sigma;
  config.epochs = a.epochs;
  config.samples_per_epoch = a.samples_per_epoch;
  config.batch = a.batch;
  config.lr = a.lr;
  config.seed = a.seed;
  config.threads = a.threads;
  config.val_windows = a.val_windows;
  if (a.select_by != "angle" && a.select_by != "loss")
    throw InputError("--select-by", "unknown '" + a.select_by + "' (angle, loss)");
  config.select_by_loss = a.select_by == "loss";
  config.patience = a.patience;
  config.lr_plateau = a.lr_plateau;
  config.out = a.out;
  config.log_csv = a.log.empty() ? a.out + ".csv" : a.log;
  config.checkpoint = a.checkpoint.empty() ? a.out + ".ckpt" : a.checkpoint;
  config.resume = a.resume;
  config.init_model = a.init;
  config.Check();  // before the data is read (Train checks again with the loss's frame period)

  const SplitScheme scheme = a.split.Scheme();
  std::printf("split by %s\n", scheme.Describe().c_str());
  ProgressBar load_bar;
  MotionSet train = MotionSet::Load(
      a.data, Split::kTrain, a.max_files, a.threads,
      [&](int d, int t) { PrintLoad(d, t, &load_bar, "train split"); }, scheme);
  const std::optional<Split> val_split = ParseSplit(a.val_split);
  if (!val_split || *val_split == Split::kTrain)
    throw InputError("--val-split", "'" + a.val_split + "' is not dev or test");
  MotionSet dev = MotionSet::Load(
      a.data, *val_split, a.max_dev_files, a.threads,
      [&](int d, int t) { PrintLoad(d, t, &load_bar, a.val_split + " split"); }, scheme);
  for (const std::string& dir : a.pipeline_data) {
    const int train_pairs = train.AttachPipelineOutputs(dir);
    const int dev_pairs = dev.AttachPipelineOutputs(dir);
    if (train_pairs == 0 && dev_pairs == 0) {
      throw InputError(dir, "none of the train or " + a.val_split +
                                " split's files is here (--pipeline-data)");
    }
    std::printf("pipeline data %s: %d train and %d %s clips paired\n", dir.c_str(), train_pairs,
                dev_pairs, a.val_split.c_str());
  }
  const double fps = 1.0 / train.frame_time_s();
  config.loss = a.loss == "mse" ? LossConfig::Mse(fps) : LossConfig::Weights(a.alpha, a.beta, fps);
  std::printf("data: %zu train files (%lld frames), %zu dev files (%lld frames), %.3g fps\n",
              train.clips().size(), static_cast<long long>(train.total_frames()),
              dev.clips().size(), static_cast<long long>(dev.total_frames()), fps);

  const std::string record = nlohmann::ordered_json{{"command", command},
                                             {"data", a.data},
                                             {"split_by", scheme.Describe()},
                                             {"data_license", a.data_license}}
                                 .dump();
  config.training_record = record;

  TrainCallbacks callbacks;
  ProgressBar bar;
  callbacks.log = [&](const std::string& line) {
    bar.Clear();
    std::printf("%s\n", line.c_str());
    std::fflush(stdout);
  };
  callbacks.progress = [&](const TrainProgress& p) {
    char suffix[64];
    std::snprintf(suffix, sizeof(suffix), "loss %.4g", p.running_loss);
    bar.Update(static_cast<double>(p.samples), static_cast<double>(p.samples_per_epoch),
               p.samples_per_s, "samples/s", p.eta_s,
               "epoch " + std::to_string(p.epoch) + "/" + std::to_string(p.epochs), suffix);
  };
  callbacks.epoch = [&](const EpochStats& s) {
    bar.Clear();
    std::printf(
        "epoch %d: train loss %.5g, val loss %.5g, val angle MSE %.4f deg^2 (RMSE %.3f deg)%s, lr "
        "%.3g, %.0f samples/s, %s\n",
        s.epoch, s.train_loss, s.val_loss, s.val_angle_mse, std::sqrt(s.val_angle_mse),
        s.improved ? " *" : "",
        s.lr, s.samples_per_s, ProgressBar::FormatDuration(s.seconds).c_str());
    std::fflush(stdout);
  };
  const TrainResult result = Train(config, train, dev, callbacks);
  std::printf(
      "done: %d epochs, best epoch %d, val loss %.5g, val angle RMSE %.3f deg, %.0f samples/s; "
      "model %s, log %s\n",
      result.epochs_run, result.best_epoch, result.best_val_loss,
      std::sqrt(result.best_val_angle_mse),
      result.samples_per_s, config.out.c_str(), config.log_csv.c_str());
  return 0;
}

int RunModelInfo(const std::string& path) {
  const DenoiserModel model = DenoiserModel::Load(path);
  const ModelInfo& info = model.info();
  std::string widths, blocks;
  for (int w : info.net.widths) widths += (widths.empty() ? "" : ",") + std::to_string(w);
  for (int b : info.net.blocks) blocks += (blocks.empty() ? "" : ",") + std::to_string(b);
  std::printf(
      "%s: %s widths %s blocks %s, %s, window %d, %.3g fps, %d joints, %lld parameters, %.3f MFLOP "
      "per window\n",
      path.c_str(), ArchName(info.net.arch).c_str(), widths.c_str(), blocks.c_str(),
      RepresentationName(info.representation).c_str(), info.window, info.fps, info.num_joints,
      static_cast<long long>(model.num_parameters()), model.flops_per_window() / 1e6);
  std::printf("joints: %s\ntraining: %s\n", info.layout_signature.c_str(),
              info.training_json.c_str());
  return 0;
}

// The chain's model (mocapd, process, denoise, eval-pipeline) and the paper-noise model (the
// paper's reproduction: eval-denoise).
std::string DefaultModelPath() { return BundledModelsDir() + "/default.pt"; }
std::string PaperModelPath() { return BundledModelsDir() + "/paper.pt"; }

// The tuned filter file shipped for a noise preset, when there is one.
std::string DefaultFiltersPath(const std::string& noise) {
  return BundledModelsDir() + "/filters-" + noise + ".json";
}

std::vector<FilterKind> ParseFilterList(const std::vector<std::string>& names) {
  std::vector<FilterKind> kinds;
  for (const std::string& n : names) {
    const auto k = ParseFilterKind(n);
    if (!k || *k == FilterKind::kNone) {
      throw InputError("--filters",
                       "unknown filter '" + n + "' (one_euro, butterworth, savgol, gaussian)");
    }
    kinds.push_back(*k);
  }
  return kinds;
}

struct EvalArgs {
  std::string data, model, json, filters_file, noise = "paper", random_noise = "corrected",
                                               split = "dev";
  std::vector<int> lookaheads = {0, 2, 4, 8};
  std::vector<std::string> filters = {"one_euro", "butterworth", "savgol", "gaussian"};
  uint64_t seed = 1;
  int max_files = 0, threads = DefaultThreads(), lanes = 64;
  double sigma_max = 10.0, units_to_mm = 10.0;
  bool no_model = false, offline = false, spike_top_joint = false, per_joint = false,
       no_ensemble = false;
  SplitArgs split_by;
};

MotionSet LoadSplit(const std::string& data, const std::string& split_name, int max_files,
                    int threads, const SplitArgs& split_by) {
  const auto split = ParseSplit(split_name);
  if (!split) throw InputError("--split", "unknown split '" + split_name + "' (train, dev, test)");
  const SplitScheme scheme = split_by.Scheme();
  std::printf("split by %s\n", scheme.Describe().c_str());
  ProgressBar bar;
  return MotionSet::Load(
      data, *split, max_files, threads,
      [&](int d, int t) { PrintLoad(d, t, &bar, split_name + " split"); }, scheme);
}

void PrintTable(const EvalReport& report) {
  std::printf("%-24s %3s %10s %10s %9s %9s %11s %8s %8s\n", "method", "L", "angle_deg", "geodesic",
              "mpjpe_mm", "accel_mm", "spike_deg", "/noisy", "/best");
  double noisy = 0;
  for (const EvalRow& r : report.rows) {
    if (r.method == "noisy") noisy = r.metrics.angle_rmse_deg;
  }
  for (const EvalRow& r : report.rows) {
    double best_filter = INFINITY;
    for (const EvalRow& f : report.rows) {
      if (f.lookahead == r.lookahead && f.method != "noisy" && f.method != "model") {
        best_filter = std::min(best_filter, f.metrics.angle_rmse_deg);
      }
    }
    char best[16] = "";
    if (r.method == "model" && std::isfinite(best_filter)) {
      std::snprintf(best, sizeof(best), "%.3f", r.metrics.angle_rmse_deg / best_filter);
    }
    const std::string l = r.lookahead < 0 ? "off" : std::to_string(r.lookahead);
    std::printf("%-24s %3s %10.3f %10.3f %9.2f %9.3f %11.3f %8.3f %8s\n", r.method.c_str(),
                l.c_str(), r.metrics.angle_rmse_deg, r.metrics.geodesic_deg, r.metrics.mpjpe_mm,
                r.metrics.accel_mm, r.metrics.spike_angle_rmse_deg,
                noisy > 0 ? r.metrics.angle_rmse_deg / noisy : 0.0, best);
  }
}

int RunEval(const EvalArgs& a) {
  EvalConfig config;
  config.noise = NoiseFromFlags(a.noise, a.random_noise, a.sigma_max, a.spike_top_joint);
  config.seed = a.seed;
  config.lookaheads = a.lookaheads;
  config.filters = ParseFilterList(a.filters);
  config.zero_phase = a.offline;
  config.units_to_mm = a.units_to_mm;
  config.threads = a.threads;
  config.lanes = a.lanes;
  config.ensemble = !a.no_ensemble;
  const std::string filters_file =
      a.filters_file.empty() ? DefaultFiltersPath(a.noise) : a.filters_file;
  std::error_code ec;
  if (!a.filters_file.empty() || std::filesystem::exists(filters_file, ec)) {
    config.tuned = TunedFilters::Load(filters_file);
    std::printf("filters: %s\n", filters_file.c_str());
  } else {
    std::printf("filters: untuned defaults (no %s)\n", filters_file.c_str());
  }
  std::shared_ptr<const DenoiserModel> model;
  if (!a.no_model) {
    const std::string path = a.model.empty() ? PaperModelPath() : a.model;
    model = std::make_shared<const DenoiserModel>(DenoiserModel::Load(path));
    for (int l : a.lookaheads) {
      if (l < 0 || l >= model->info().window) {
        throw InputError("--lookahead", std::to_string(l) + " is outside 0.." +
                                            std::to_string(model->info().window - 1) +
                                            " (the model's window is " +
                                            std::to_string(model->info().window) + ")");
      }
    }
    std::printf("model: %s\n", path.c_str());
  }
  const MotionSet set = LoadSplit(a.data, a.split, a.max_files, a.threads, a.split_by);
  if (model) model->CheckLayout(set.layout(), a.data);
  std::printf("data: %zu %s files, %lld frames; noise %s (%s, sigma_max %g deg), seed %llu\n",
              set.clips().size(), a.split.c_str(), static_cast<long long>(set.total_frames()),
              a.noise.c_str(), RandomNoiseName(config.noise.random).c_str(),
              config.noise.sigma_max_deg, static_cast<unsigned long long>(a.seed));
  ProgressBar bar;
  const EvalReport report =
      EvaluateDenoise(set, config, model, [&](const std::string& what, double done, double total) {
        bar.Update(done, total, done, "methods", -1, "eval " + what);
      });
  bar.Clear();
  PrintTable(report);
  if (a.per_joint) {
    std::printf("\nangle RMSE per joint (deg, the joint's three angles in listed order):\n%-14s",
                "joint");
    for (const EvalRow& r : report.rows) {
      std::printf(" %16s", (r.method.substr(0, 11) +
                            (r.lookahead >= 0 ? " L" + std::to_string(r.lookahead) : ""))
                               .c_str());
    }
    std::printf("\n");
    for (int f = 0; f < set.layout().num_joints(); ++f) {
      std::printf("%-14s", set.layout().names[f].c_str());
      for (const EvalRow& r : report.rows) {
        const auto& v = r.metrics.angle_rmse_per_angle_deg;
        std::printf("  %4.1f %4.1f %4.1f", v[3 * f], v[3 * f + 1], v[3 * f + 2]);
      }
      std::printf("\n");
    }
  }
  if (!a.json.empty()) {
    std::ofstream out(a.json);
    if (!out) throw InputError(a.json, "cannot write");
    out << report.ToJson() << "\n";
    std::printf("wrote %s\n", a.json.c_str());
  }
  return 0;
}

struct TuneArgs {
  std::string data, out, noise = "paper", random_noise = "corrected", split = "dev";
  std::string pipeline_data;  // twins from `mocap eval-pipeline --write-ik`: tune on them
  bool split_given = false;
  std::vector<int> lookaheads = {0, 2, 4, 8};
  std::vector<std::string> filters = {"one_euro", "butterworth", "savgol", "gaussian"};
  uint64_t seed = 1;
  int max_files = 0, threads = DefaultThreads();
  double sigma_max = 10.0;
  bool spike_top_joint = false;
  SplitArgs split_by;
};

int RunTune(const TuneArgs& a, const std::string& command) {
  TuneConfig config;
  config.noise = NoiseFromFlags(a.noise, a.random_noise, a.sigma_max, a.spike_top_joint);
  config.seed = a.seed;
  config.lookaheads = a.lookaheads;
  config.filters = ParseFilterList(a.filters);
  config.threads = a.threads;
  const bool pipeline = !a.pipeline_data.empty();
  config.by_mpjpe = pipeline;  // the chain's bone twists dominate its angle RMSE (TuneConfig)
  // The twins are made from train files (`eval-pipeline --split train`): tune on those.
  const std::string split = pipeline && !a.split_given ? "train" : a.split;
  MotionSet set = LoadSplit(a.data, split, a.max_files, a.threads, a.split_by);
  if (pipeline) {
    set.AttachPipelineOutputs(a.pipeline_data);
    if (set.KeepPaired() == 0)
      throw InputError(a.pipeline_data, "none of the " + split + " split's files is here");
    std::printf("data: %zu %s files paired with their pipeline output in %s, %lld frames\n",
                set.clips().size(), split.c_str(), a.pipeline_data.c_str(),
                static_cast<long long>(set.total_frames()));
  } else {
    std::printf("data: %zu %s files, %lld frames; noise %s, seed %llu\n", set.clips().size(),
                split.c_str(), static_cast<long long>(set.total_frames()), a.noise.c_str(),
                static_cast<unsigned long long>(a.seed));
  }
  ProgressBar bar;
  std::vector<TuneRow> rows;
  const EvalProgress progress = [&](const std::string& what, double done, double total) {
    bar.Update(done, total, done, "candidates", -1, "tune " + what);
  };
  TunedFilters tuned = pipeline ? TuneFilters(set, PipelineClips(set), config, &rows, progress)
                                : TuneFilters(set, config, &rows, progress);
  tuned.fps = 1.0 / set.frame_time_s();
  bar.Clear();
  std::printf("%-12s %3s %10s %9s %5s  %s\n", "filter", "L", "angle_deg",
              pipeline ? "mpjpe_mm" : "", "grid", "parameters");
  for (const TuneRow& r : rows) {
    std::printf("%-12s %3s %10.3f %9s %5d  %s\n",
                r.lookahead < 0 ? "zero_phase" : FilterName(r.kind).c_str(),
                r.lookahead < 0 ? "off" : std::to_string(r.lookahead).c_str(), r.angle_rmse_deg,
                pipeline ? std::to_string(r.mpjpe_mm).substr(0, 7).c_str() : "", r.candidates,
                r.params.Describe().c_str());
  }
  if (!a.out.empty()) {
    tuned.Save(a.out, nlohmann::ordered_json{{"command", command},
                                     {"files", set.clips().size()},
                                     {"split", split},
                                     {"split_by", a.split_by.Scheme().Describe()},
                                     {"noise", pipeline ? std::string("pipeline") : a.noise},
                                     {"seed", a.seed}}
                          .dump());
    std::printf("wrote %s\n", a.out.c_str());
  }
  return 0;
}

struct DenoiseArgs {
  std::string in, out, model, filter, add_noise, noisy_out, spike_donor, random_noise = "corrected";
  int lookahead = 8;
  uint64_t seed = 1;
  double sigma_max = 10.0;
};

int RunDenoise(const DenoiseArgs& a) {
  Bvh bvh = ReadBvhClip(a.in);
  const ChannelLayout layout = ChannelLayout::FromSkeleton(bvh.skeleton);
  Motion& motion = bvh.motion;
  const int C = motion.num_channels;
  if (!a.add_noise.empty()) {
    const NoiseConfig noise = NoiseFromFlags(a.add_noise, a.random_noise, a.sigma_max, false);
    const int na = layout.num_angles();
    std::vector<double> donor_angles;
    std::vector<AngleClip> donors;
    if (noise.spikes) {
      if (a.spike_donor.empty())
        throw InputError("--add-noise",
                         "spikes borrow from another motion: give --spike-donor FILE");
      const Bvh donor = ReadBvhClip(a.spike_donor);
      if (ChannelLayout::FromSkeleton(donor.skeleton).Signature() != layout.Signature()) {
        throw InputError(a.spike_donor, "skeleton differs from " + a.in + "'s");
      }
      donor_angles.resize(static_cast<size_t>(donor.motion.num_frames) * na);
      for (int t = 0; t < donor.motion.num_frames; ++t)
        layout.AnglesFromFrame(donor.motion.frame(t), &donor_angles[t * na]);
      donors.push_back({donor_angles.data(), donor.motion.num_frames});
    }
    std::vector<double> angles(static_cast<size_t>(motion.num_frames) * na);
    for (int t = 0; t < motion.num_frames; ++t)
      layout.AnglesFromFrame(motion.frame(t), &angles[t * na]);
    Rng rng(a.seed);
    const NoiseRecord record =
        CorruptAngles(layout, noise, donors, -1, angles.data(), motion.num_frames, 0, nullptr, rng);
    for (int t = 0; t < motion.num_frames; ++t)
      layout.AnglesToFrame(&angles[t * na], motion.frame(t));
    std::printf("noise: sigma %.2f deg, %d spikes\n", record.sigma_deg, record.spikes);
    if (!a.noisy_out.empty()) WriteBvh(a.noisy_out, bvh.skeleton, motion);
  }
  StreamingConfig config;
  config.lookahead = a.lookahead;
  config.fps = motion.fps();
  config.max_subjects = 1;
  std::shared_ptr<const DenoiserModel> model;
  if (a.filter.empty()) {
    model = std::make_shared<const DenoiserModel>(
        DenoiserModel::Load(a.model.empty() ? DefaultModelPath() : a.model));
    SetTorchThreads(1);
  } else {
    const auto kind = ParseFilterKind(a.filter);
    if (!kind) throw InputError("--filter", "unknown filter '" + a.filter + "'");
    config.backend = StreamingConfig::Backend::kFilter;
    config.filter = TunedFilters::Defaults().Get(*kind, a.lookahead);
    std::error_code ec;
    if (std::filesystem::exists(DefaultFiltersPath("paper"), ec)) {
      config.filter = TunedFilters::Load(DefaultFiltersPath("paper")).Get(*kind, a.lookahead);
    }
    config.window = std::max(16, a.lookahead + 1);
  }
  StreamingDenoiser denoiser(bvh.skeleton, config, model);
  Motion out = motion;
  std::vector<double> buffer(C);
  StreamOutput output;
  output.channels = buffer.data();
  int emitted = 0;
  for (int t = 0; emitted < motion.num_frames; ++t) {
    StreamInput input;
    input.kind = t < motion.num_frames ? StreamInputKind::kFrame : StreamInputKind::kFlush;
    input.channels = t < motion.num_frames ? motion.frame(t) : nullptr;
    denoiser.Push(Span<const StreamInput>(&input, 1), Span<StreamOutput>(&output, 1));
    if (output.ready) {
      std::copy(buffer.begin(), buffer.end(), out.frame(static_cast<int>(output.frame)));
      ++emitted;
    }
  }
  WriteBvh(a.out, bvh.skeleton, out);
  std::printf("%s: %d frames denoised (%s, lookahead %d)\n", a.out.c_str(), motion.num_frames,
              a.filter.empty() ? "model" : a.filter.c_str(), a.lookahead);
  return 0;
}

}  // namespace

void AddDenoiseCommands(CLI::App& app) {
  auto t = std::make_shared<TrainArgs>();
  CLI::App* train = app.add_subcommand(
      "train",
      "Train the denoiser on the train split of a folder of BVH files (validation: the dev split). "
      "Writes the best model (by validation) to --out, a CSV log and a checkpoint for --resume.");
  train
      ->add_option("--data", t->data,
                   "folder of BVH files (split by file name: see docs/denoiser.md)")
      ->required();
  train->add_option("--out", t->out, "model file to write (the best epoch by validation)")
      ->required();
  train
      ->add_option("--arch", t->arch,
                   "network: unet1d (compact real-time default) or resnet50 (the paper's)")
      ->capture_default_str();
  train
      ->add_option("--widths", t->widths,
                   "unet1d: channels per time resolution (default 128,160,192); "
                   "resnet50: the base width (default 64)")
      ->delimiter(',');
  train
      ->add_option("--blocks", t->blocks,
                   "unet1d: residual blocks per resolution (default 1,1,2); "
                   "resnet50: bottleneck blocks per stage (default 3,4,6,3)")
      ->delimiter(',');
  train
      ->add_option("--representation", t->representation,
                   "euler (raw degrees, the paper), euler-unwrapped, rot6d")
      ->capture_default_str();
  train->add_option("--window", t->window, "frames per window (T)")->capture_default_str();
  train
      ->add_option("--input", t->input,
                   "relative (the window around its mean, plus the mean as context), "
                   "relative-only (the window around its mean alone: how the pose moves, not "
                   "which pose it is, so no posture of the training performers is learnt) or "
                   "absolute (normalised features)")
      ->capture_default_str();
  train
      ->add_option("--max-correction-deg", t->max_correction_deg,
                   "bounded correction: the output is the input plus c*tanh(n/c) of the "
                   "network's correction n, so no rotation moves by more than this (0: unbounded)")
      ->check(CLI::Range(0.0, 180.0))
      ->capture_default_str();
  train->add_option("--loss", t->loss, "deriv (angle + derivative terms, the paper's) or mse")
      ->capture_default_str();
  train
      ->add_option("--loss-weights", t->loss_weights,
                   "uniform (every joint alike, the paper) or reach (a joint's error weighted by "
                   "how far it moves the joints below it: the hips more than a wrist)")
      ->capture_default_str();
  train
      ->add_option("--base-sigma", t->base_sigma,
                   "the correction is added to the window smoothed by a Gaussian of this many "
                   "frames (a classical filter's answer), not to the raw input; 0: the input")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  train
      ->add_option("--position-weight", t->position_weight,
                   "adds a position term (rot6d): forward kinematics of the output against the "
                   "target's, positions and their derivatives (alpha, beta) in units of the "
                   "skeleton's size, times this; 0: none")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  train
      ->add_option("--loss-lookaheads", t->loss_lookaheads,
                   "weight each frame of a window by how the streaming filter uses it at these "
                   "lookaheads (in window frames): it emits only a window's last L + 1 frames, "
                   "the last one most (docs/denoiser.md); none: every frame alike (the paper)")
      ->delimiter(',');
  train->add_option("--alpha", t->alpha, "weight of the first-derivative term (deriv)")
      ->capture_default_str();
  train->add_option("--beta", t->beta, "weight of the second-derivative term (deriv)")
      ->capture_default_str();
  train->add_option("--noise", t->noise, "paper (random + spikes), random, spikes")
      ->capture_default_str();
  train->add_option("--random-noise", t->random_noise, "corrected (the paper's) or naive")
      ->capture_default_str();
  train
      ->add_option("--sigma-max", t->sigma_max,
                   "random noise: sigma ~ U(0, sigma-max) degrees per sample")
      ->capture_default_str();
  train->add_flag("--spike-top-joint", t->spike_top_joint,
                  "let spikes hit the topmost feature joint (the heading) too");
  train
      ->add_option("--startup-prob", t->startup_prob,
                   "share of windows that imitate a stream's start")
      ->capture_default_str();
  train
      ->add_option("--pipeline-data", t->pipeline_data,
                   "folders of the same clips as the camera pipeline measured them (`mocap "
                   "eval-pipeline --split train --methods none --write-ik DIR`, and of the "
                   "--val-split for validation): their windows take these as the noisy input "
                   "(--pipeline-prob of the time), the clip as the target")
      ->check(CLI::ExistingDirectory);
  train
      ->add_option("--init", t->init,
                   "fine-tune this model (its network, window, representation and input must "
                   "match the flags'), with a fresh optimizer and validation record")
      ->check(CLI::ExistingFile);
  train
      ->add_option("--pipeline-prob", t->pipeline_prob,
                   "share of a paired clip's windows whose input is the pipeline's output")
      ->check(CLI::Range(0.0, 1.0))
      ->capture_default_str();
  train->add_option("--gap-prob", t->gap_prob, "share of windows with a held-frame gap")
      ->capture_default_str();
  train
      ->add_option("--speed-augment", t->speed_augment,
                   "play each training window at a speed drawn log-uniformly from MIN..MAX "
                   "(rotations slerped; a twin's error taken from the nearest clip frame); "
                   "validation windows play at 1")
      ->expected(1, 2)  // one value is refused by name (CLI11 would print "x 2")
      ->type_name("MIN,MAX")
      ->delimiter(',')
      ->capture_default_str();
  train->add_option("--epochs", t->epochs, "epochs")->capture_default_str();
  train->add_option("--samples-per-epoch", t->samples_per_epoch, "training windows per epoch")
      ->capture_default_str();
  train->add_option("--batch", t->batch, "windows per batch")->capture_default_str();
  train->add_option("--lr", t->lr, "Adam learning rate")->capture_default_str();
  train->add_option("--seed", t->seed, "seed of initialisation, sampling and noise")
      ->capture_default_str();
  train->add_option("--threads", t->threads,
                    "libtorch and sample-making threads (default: all cores)");
  train->add_option("--val-windows", t->val_windows, "fixed dev windows for validation")
      ->capture_default_str();
  train
      ->add_option("--select-by", t->select_by,
                   "the validation figure that picks the best epoch and drives --patience and "
                   "--lr-plateau: angle (wrapped Euler-angle MSE, the paper's) or loss (the "
                   "training loss; use it with --pipeline-data, whose Euler triples may be "
                   "another branch of the same rotation)")
      ->capture_default_str();
  train
      ->add_option("--patience", t->patience,
                   "stop after this many epochs without a better validation (0: never)")
      ->capture_default_str();
  train
      ->add_option("--lr-plateau", t->lr_plateau,
                   "halve lr after this many epochs without improvement (0: never)")
      ->capture_default_str();
  train->add_option("--max-files", t->max_files, "use at most this many train files (0: all)")
      ->capture_default_str();
  train->add_option("--max-dev-files", t->max_dev_files, "use at most this many dev files (0: all)")
      ->capture_default_str();
  train
      ->add_option("--val-split", t->val_split,
                   "the split that validates each epoch: dev (the held-out styles with --split-by "
                   "style) or test (other takes of the training styles: keeps the held-out styles "
                   "unseen by the choice of epoch)")
      ->capture_default_str();
  train->add_option("--log", t->log, "CSV log (default OUT.csv)");
  train->add_option("--checkpoint", t->checkpoint,
                    "checkpoint written after every epoch (default OUT.ckpt)");
  AddSplitOptions(train, &t->split);
  train->add_flag("--resume", t->resume,
                  "continue from the checkpoint (same flags give the same result)");
  train->add_option("--data-license", t->data_license,
                    "license note of the data, stored in the model's record");
  train->callback([t, train] { throw CliExit{RunTrain(*t, CommandLine(*train))}; });

  auto e = std::make_shared<EvalArgs>();
  CLI::App* eval = app.add_subcommand(
      "eval-denoise",
      "Corrupt every file of a split with seeded noise and run the noisy input, each tuned "
      "classical filter and the model over whole files in streaming mode, at each lookahead; "
      "prints a table and writes JSON");
  eval->add_option("--data", e->data, "folder of BVH files")->required();
  eval->add_option("--model", e->model,
                   "model file (default: the bundled models/paper.pt, trained on the paper's "
                   "noise; models/default.pt is trained on the camera chain's output)");
  eval->add_flag("--no-model", e->no_model, "evaluate the filters only");
  eval->add_option("--noise", e->noise, "paper (random + spikes) or random")->capture_default_str();
  eval->add_option("--random-noise", e->random_noise, "corrected or naive")->capture_default_str();
  eval->add_option("--sigma-max", e->sigma_max, "random noise: sigma ~ U(0, sigma-max) per file")
      ->capture_default_str();
  eval->add_flag("--spike-top-joint", e->spike_top_joint,
                 "let spikes hit the topmost feature joint too");
  eval->add_option("--seed", e->seed, "noise seed")->capture_default_str();
  eval->add_option("--lookahead", e->lookaheads, "lookaheads to evaluate")
      ->delimiter(',')
      ->capture_default_str();
  eval->add_option("--filters", e->filters, "baselines")->delimiter(',')->capture_default_str();
  eval->add_option("--tuned", e->filters_file,
                   "tuned filter parameters (default models/filters-NOISE.json)");
  eval->add_flag("--offline", e->offline,
                 "add the offline zero-phase Butterworth (lookahead -1: whole file)");
  eval->add_option("--split", e->split, "train, dev or test")->capture_default_str();
  AddSplitOptions(eval, &e->split_by);
  eval->add_option("--max-files", e->max_files,
                   "at most this many files, spread over the split (0: all)")
      ->capture_default_str();
  eval->add_option("--json", e->json, "write the results as JSON");
  eval->add_flag("--per-joint", e->per_joint, "also print the angle RMSE of every joint's angles");
  eval->add_flag("--no-ensemble", e->no_ensemble,
                 "emit each frame from the last window that holds it, not the mean of all L+1");
  eval->add_option("--units-to-mm", e->units_to_mm, "millimetres per unit of the data (cm: 10)")
      ->capture_default_str();
  eval->add_option("--threads", e->threads, "threads (default: all cores)");
  eval->add_option("--lanes", e->lanes, "files streamed side by side through the model")
      ->capture_default_str();
  eval->callback([e] { throw CliExit{RunEval(*e)}; });

  auto u = std::make_shared<TuneArgs>();
  CLI::App* tune = app.add_subcommand(
      "tune-filters",
      "Grid-search the classical filters' parameters on a split (dev) by angle RMSE under "
      "seeded noise, per lookahead, or on the camera chain's own output (--pipeline-data); "
      "prints the best and writes them as JSON");
  tune->add_option("--data", u->data, "folder of BVH files")->required();
  tune->add_option("--out", u->out,
                   "write the tuned parameters (JSON, read by eval-denoise --tuned)");
  tune->add_option("--pipeline-data", u->pipeline_data,
                   "folder of the clips as the camera pipeline measured them (`mocap "
                   "eval-pipeline --split train --methods none --write-ik DIR`): tune on those "
                   "instead of --noise (split train unless --split says otherwise); the result "
                   "shipped as models/filters-pipeline.json is what mocapd, `mocap process` and "
                   "eval-pipeline use");
  tune->add_option("--noise", u->noise, "paper or random")->capture_default_str();
  tune->add_option("--random-noise", u->random_noise, "corrected or naive")->capture_default_str();
  tune->add_option("--sigma-max", u->sigma_max, "random noise sigma max")->capture_default_str();
  tune->add_option("--seed", u->seed, "noise seed")->capture_default_str();
  tune->add_option("--lookahead", u->lookaheads, "lookaheads")
      ->delimiter(',')
      ->capture_default_str();
  tune->add_option("--filters", u->filters, "filters to tune")
      ->delimiter(',')
      ->capture_default_str();
  tune->add_option("--split", u->split, "train, dev or test")->capture_default_str();
  AddSplitOptions(tune, &u->split_by);
  tune->add_option("--max-files", u->max_files, "at most this many files (0: all)")
      ->capture_default_str();
  tune->add_option("--threads", u->threads, "threads (default: all cores)");
  tune->callback([u, tune] {
    u->split_given = tune->count("--split") > 0;
    throw CliExit{RunTune(*u, CommandLine(*tune))};
  });

  auto d = std::make_shared<DenoiseArgs>();
  CLI::App* denoise = app.add_subcommand(
      "denoise",
      "Stream one BVH file through the denoiser (or a classical filter) and write the result");
  denoise->add_option("in", d->in, "input BVH")->required();
  denoise->add_option("out", d->out, "output BVH")->required();
  denoise->add_option("--model", d->model, "model file (default: the bundled models/default.pt)");
  denoise->add_option(
      "--filter", d->filter,
      "use a tuned classical filter instead: one_euro, butterworth, savgol, gaussian");
  denoise->add_option("--lookahead", d->lookahead, "frames of lookahead (latency)")
      ->capture_default_str();
  denoise->add_option("--add-noise", d->add_noise,
                      "corrupt the input first: random, or paper (with --spike-donor)");
  denoise->add_option("--spike-donor", d->spike_donor,
                      "BVH file the spikes borrow their rotations from");
  denoise->add_option("--random-noise", d->random_noise, "corrected or naive")
      ->capture_default_str();
  denoise->add_option("--sigma-max", d->sigma_max, "random noise sigma max")->capture_default_str();
  denoise->add_option("--seed", d->seed, "noise seed")->capture_default_str();
  denoise->add_option("--noisy-out", d->noisy_out, "also write the corrupted input");
  denoise->callback([d] { throw CliExit{RunDenoise(*d)}; });

  CLI::App* model = app.add_subcommand("model", "Inspect denoiser model files");
  model->require_subcommand(1);
  auto model_path = std::make_shared<std::string>();
  CLI::App* info =
      model->add_subcommand("info", "Architecture, parameters, FLOPs per window, training record");
  info->add_option("file", *model_path, "model file")->required();
  info->callback([model_path] { throw CliExit{RunModelInfo(*model_path)}; });
}

}  // namespace mocap::cli
