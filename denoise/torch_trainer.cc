// The libtorch side of training (part of libmocap_torch.so): see trainer.h.
#include "denoise/trainer.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <future>
#include <nlohmann/json.hpp>

#include "denoise/parallel_for.h"
#include "denoise/torch_net.h"
#include "ik/input_error.h"

namespace mocap {
namespace {

using nlohmann::json;
using Clock = std::chrono::steady_clock;

double Seconds(Clock::time_point since) {
  return std::chrono::duration<double>(Clock::now() - since).count();
}

// The loss's three terms of an error d (B, T, N): mean square of d, of its first and of its
// second time difference (per dt and dt^2), weighted by alpha and beta, over 3.
torch::Tensor ThreeTerms(const LossConfig& c, const torch::Tensor& d) {
  const int64_t T = d.size(1);
  // Per frame weights (1, T, 1), or undefined: every frame alike.
  torch::Tensor w;
  if (!c.frame_weights.empty()) {
    w = torch::tensor(c.frame_weights).to(d.dtype()).reshape({1, T, 1});
  }
  auto mean_square = [&](const torch::Tensor& e, const torch::Tensor& weight) {
    return weight.defined() ? (e.pow(2) * weight).mean() : e.pow(2).mean();
  };
  torch::Tensor sum = mean_square(d, w);
  if (c.alpha != 0.0 && T >= 2) {
    const torch::Tensor d1 = (d.narrow(1, 1, T - 1) - d.narrow(1, 0, T - 1)) / c.dt_s;
    const torch::Tensor w1 =
        w.defined() ? (w.narrow(1, 1, T - 1) + w.narrow(1, 0, T - 1)) / 2.0 : torch::Tensor();
    sum = sum + c.alpha * mean_square(d1, w1);
  }
  if (c.beta != 0.0 && T >= 3) {
    const torch::Tensor d2 =
        (d.narrow(1, 2, T - 2) - 2.0 * d.narrow(1, 1, T - 2) + d.narrow(1, 0, T - 2)) /
        (c.dt_s * c.dt_s);
    sum = sum + c.beta * mean_square(d2, w.defined() ? w.narrow(1, 1, T - 2) : torch::Tensor());
  }
  return sum / 3.0;
}

// Forward kinematics of rot6d features (B, T, 6 J) -> points (B, T, 3 P): every feature joint,
// then every leaf, relative to the top feature joint, in the skeleton's size units; with
// `root` (B, T, 3, defined), every point moved by it (the root's own error).
torch::Tensor FkPoints(const LossConfig::Kinematics& k, const torch::Tensor& features,
                       const torch::Tensor& root = {}) {
  const int64_t B = features.size(0), T = features.size(1);
  const int64_t J = static_cast<int64_t>(k.parent.size());
  const torch::Tensor r6 = features.reshape({B, T, J, 6});
  const torch::Tensor a = r6.narrow(3, 0, 3), b = r6.narrow(3, 3, 3);
  const torch::Tensor c0 = a / a.norm(2, 3, true).clamp_min(1e-6);
  const torch::Tensor b_orth = b - (c0 * b).sum(3, true) * c0;
  const torch::Tensor c1 = b_orth / b_orth.norm(2, 3, true).clamp_min(1e-6);
  const torch::Tensor local = torch::stack({c0, c1, torch::cross(c0, c1, 3)}, 4);  // columns
  const auto options = features.options();
  const torch::Tensor offsets = torch::tensor(k.offset).to(options.dtype()).reshape({J, 3, 1});
  std::vector<torch::Tensor> rotation(J), position(J);
  for (int64_t f = 0; f < J; ++f) {
    const torch::Tensor r = local.select(2, f);  // (B, T, 3, 3)
    const int p = k.parent[f];
    if (p < 0) {
      rotation[f] = r;
      position[f] = torch::zeros({B, T, 3}, options);
    } else {
      rotation[f] = torch::matmul(rotation[p], r);
      position[f] = position[p] + torch::matmul(rotation[p], offsets[f]).squeeze(-1);
    }
  }
  std::vector<torch::Tensor> points = position;
  if (!k.leaf_parent.empty()) {
    const int64_t L = static_cast<int64_t>(k.leaf_parent.size());
    const torch::Tensor leaf = torch::tensor(k.leaf_offset).to(options.dtype()).reshape({L, 3, 1});
    for (int64_t l = 0; l < L; ++l) {
      const int c = k.leaf_parent[l];
      points.push_back(position[c] + torch::matmul(rotation[c], leaf[l]).squeeze(-1));
    }
  }
  torch::Tensor all = torch::stack(points, 2);  // (B, T, P, 3)
  if (root.defined()) all = all + root.to(all.dtype()).unsqueeze(2);
  return all.reshape({B, T, -1});
}

// `root_offset` (B, T, 3, optional): the input's root error in file units (WindowSampler), so
// the position term sees the pose where the chain puts it: an angle that compensates the root
// is right there, and fixing it alone moves the body off.
torch::Tensor LossTensor(const LossConfig& c, const torch::Tensor& prediction,
                         const torch::Tensor& target, const torch::Tensor& root_offset = {}) {
  // (B, T, F); derivatives of d = derivative errors. Weighted: d scaled by sqrt(weight).
  torch::Tensor d = prediction - target;
  if (!c.feature_weights.empty()) {
    d = d * torch::tensor(c.feature_weights).sqrt().to(d.dtype());
  }
  torch::Tensor loss = ThreeTerms(c, d);
  if (c.position_weight > 0.0) {
    const torch::Tensor root =
        root_offset.defined() ? root_offset / c.fk.scale : torch::Tensor();
    loss = loss + c.position_weight * ThreeTerms(c, FkPoints(c.fk, prediction, root) -
                                                          FkPoints(c.fk, target));
  }
  return loss;
}

// A batch of training pairs: encoded noisy input and encoded target.
struct Batch {
  std::vector<float> input, target;
  std::vector<float> root_offset;  // count x window x 3 (WindowSampler::Sample)
};

// The chain smooths the root with its own filter before anyone sees it: the position term gets
// the root's error smoothed the same way in spirit (a Gaussian of 2 frames along the window), so
// the network learns to keep a slow root error's compensation, not to mirror its jitter.
constexpr float kRootSmoothingFrames = 2.0f;

void SmoothRootOffsets(int window, double* root) {
  thread_local std::vector<float> smoother;
  thread_local std::vector<double> smoothed;
  if (static_cast<int>(smoother.size()) != window * window)
    smoother = BaseSmoother(window, kRootSmoothingFrames);
  smoothed.assign(static_cast<size_t>(window) * 3, 0.0);
  for (int t = 0; t < window; ++t)
    for (int u = 0; u < window; ++u)
      for (int a = 0; a < 3; ++a)
        smoothed[t * 3 + a] += smoother[static_cast<size_t>(t) * window + u] * root[u * 3 + a];
  std::copy(smoothed.begin(), smoothed.end(), root);
}

void MakeBatch(const WindowSampler& sampler, const ChannelLayout& layout, Representation rep,
               int window, uint64_t seed, uint64_t stream, int64_t first_sample, int count,
               int threads, Batch* batch) {
  const int na = layout.num_angles();
  const int F = FeatureWidth(rep, layout.num_joints());
  batch->input.resize(static_cast<size_t>(count) * window * F);
  batch->target.resize(batch->input.size());
  batch->root_offset.resize(static_cast<size_t>(count) * window * 3);
  ParallelFor(count, threads, [&](int i) {
    thread_local std::vector<double> clean, noisy, root;
    clean.resize(static_cast<size_t>(window) * na);
    noisy.resize(clean.size());
    root.resize(static_cast<size_t>(window) * 3);
    Rng rng;
    rng.Seed(seed, stream, static_cast<uint64_t>(first_sample + i));
    sampler.Sample(rng, clean.data(), noisy.data(), nullptr, root.data());
    SmoothRootOffsets(window, root.data());
    std::copy(root.begin(), root.end(),
              batch->root_offset.begin() + static_cast<size_t>(i) * window * 3);
    float* in = batch->input.data() + static_cast<size_t>(i) * window * F;
    EncodeWindow(rep, layout, noisy.data(), window, in);
    EncodeTarget(rep, layout, clean.data(), noisy.data(), window,
                 batch->target.data() + static_cast<size_t>(i) * window * F);
  });
}

// Per-feature mean and standard deviation of the noisy inputs, and the spread of a window's
// features around the window's mean (for relative input).
void Normalisation(const WindowSampler& sampler, const ChannelLayout& layout, Representation rep,
                   int window, uint64_t seed, int threads, int windows, std::vector<float>* mean,
                   std::vector<float>* stddev, std::vector<float>* relative_std) {
  const int kWindows = std::clamp(windows, 1024, 8192);
  Batch batch;
  MakeBatch(sampler, layout, rep, window, seed, /*stream=*/1000003, 0, kWindows, threads, &batch);
  const int F = FeatureWidth(rep, layout.num_joints());
  std::vector<double> sum(F, 0.0), sum2(F, 0.0), rel2(F, 0.0);
  const size_t rows = batch.input.size() / F;
  for (size_t r = 0; r < rows; ++r) {
    for (int f = 0; f < F; ++f) {
      const double v = batch.input[r * F + f];
      sum[f] += v;
      sum2[f] += v * v;
    }
  }
  for (int w = 0; w < kWindows; ++w) {
    const float* x = batch.input.data() + static_cast<size_t>(w) * window * F;
    for (int f = 0; f < F; ++f) {
      double m = 0.0;
      for (int t = 0; t < window; ++t) m += x[t * F + f];
      m /= window;
      for (int t = 0; t < window; ++t) rel2[f] += (x[t * F + f] - m) * (x[t * F + f] - m);
    }
  }
  const float floor = rep == Representation::kRot6d ? 0.01f : 1.0f;
  mean->resize(F);
  stddev->resize(F);
  relative_std->resize(F);
  for (int f = 0; f < F; ++f) {
    const double m = sum[f] / rows;
    (*mean)[f] = static_cast<float>(m);
    (*stddev)[f] =
        std::max(floor, static_cast<float>(std::sqrt(std::max(0.0, sum2[f] / rows - m * m))));
    (*relative_std)[f] = std::max(floor, static_cast<float>(std::sqrt(rel2[f] / rows)));
  }
}

void SaveAtomically(torch::serialize::OutputArchive& archive, const std::string& path) {
  const std::string tmp = path + ".tmp";
  try {
    archive.save_to(tmp);
  } catch (const c10::Error&) {
    throw InputError(path, "cannot write");
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) throw InputError(path, "cannot write: " + ec.message());
}

struct TrainerState {
  int epochs_done = 0;
  double best_val = INFINITY;  // the selection figure (TrainConfig::select_by_loss)
  double best_val_angle_mse = INFINITY, best_val_loss = INFINITY;  // at the best epoch
  int best_epoch = 0;
  int bad_epochs = 0;
  double lr = 0.0;
  int64_t samples = 0;
  double train_seconds = 0.0;

  json ToJson() const {
    return {{"epochs_done", epochs_done},
            {"best_val", best_val},
            {"best_val_angle_mse", best_val_angle_mse},
            {"best_val_loss", best_val_loss},
            {"best_epoch", best_epoch},
            {"bad_epochs", bad_epochs},
            {"lr", lr},
            {"samples", samples},
            {"train_seconds", train_seconds}};
  }
  static TrainerState FromJson(const json& j) {
    TrainerState s;
    s.epochs_done = j.at("epochs_done");
    s.best_val = j.at("best_val");
    s.best_val_angle_mse = j.value("best_val_angle_mse", s.best_val);
    s.best_val_loss = j.value("best_val_loss", INFINITY);
    s.best_epoch = j.at("best_epoch");
    s.bad_epochs = j.at("bad_epochs");
    s.lr = j.at("lr");
    s.samples = j.at("samples");
    s.train_seconds = j.at("train_seconds");
    return s;
  }
};

void SetLr(torch::optim::Adam& optimizer, double lr) {
  for (auto& group : optimizer.param_groups())
    static_cast<torch::optim::AdamOptions&>(group.options()).lr(lr);
}

}  // namespace

double TorchLoss(const LossConfig& loss, const float* prediction, const float* target, int batch,
                 int frames, int features) {
  const auto p =
      torch::from_blob(const_cast<float*>(prediction), {batch, frames, features}, torch::kFloat32);
  const auto t =
      torch::from_blob(const_cast<float*>(target), {batch, frames, features}, torch::kFloat32);
  return LossTensor(loss, p.to(torch::kFloat64), t.to(torch::kFloat64)).item<double>();
}

namespace {

using LogFn = std::function<void(const std::string&)>;

// Fixed validation windows (count x window x num_angles), the same every epoch: the dev split
// with the training's noise, no start-up or gap augmentation.
struct ValidationWindows {
  std::vector<double> clean, noisy, root_offset;
  torch::Tensor input, target;  // encoded: count x window x features
  torch::Tensor root;           // count x window x 3
};

ValidationWindows MakeValidationWindows(const TrainConfig& config, const MotionSet& dev) {
  const int T = config.windows.window, na = dev.layout().num_angles();
  WindowConfig windows = config.windows;
  windows.startup_prob = windows.gap_prob = 0.0;
  windows.speed_min = windows.speed_max = 1.0;  // validation measures the motion as it was
  const WindowSampler sampler(dev, windows);
  ValidationWindows val;
  val.clean.resize(static_cast<size_t>(config.val_windows) * T * na);
  val.noisy.resize(val.clean.size());
  val.root_offset.resize(static_cast<size_t>(config.val_windows) * T * 3);
  ParallelFor(config.val_windows, config.threads, [&](int i) {
    Rng rng;
    rng.Seed(config.seed, 2000003, static_cast<uint64_t>(i));
    sampler.Sample(rng, val.clean.data() + static_cast<size_t>(i) * T * na,
                   val.noisy.data() + static_cast<size_t>(i) * T * na, nullptr,
                   val.root_offset.data() + static_cast<size_t>(i) * T * 3);
    SmoothRootOffsets(T, val.root_offset.data() + static_cast<size_t>(i) * T * 3);
  });
  val.root = torch::tensor(std::vector<float>(val.root_offset.begin(), val.root_offset.end()))
                 .reshape({config.val_windows, T, 3});
  const Representation rep = config.representation;
  const int F = FeatureWidth(rep, dev.layout().num_joints());
  val.input = torch::empty({config.val_windows, T, F}, torch::kFloat32);
  val.target = torch::empty_like(val.input);
  for (int i = 0; i < config.val_windows; ++i) {
    const size_t offset = static_cast<size_t>(i) * T * na;
    EncodeWindow(rep, dev.layout(), val.noisy.data() + offset, T, val.input[i].data_ptr<float>());
    EncodeTarget(rep, dev.layout(), val.clean.data() + offset, val.noisy.data() + offset, T,
                 val.target[i].data_ptr<float>());
  }
  return val;
}

// The training loss over the validation windows, in chunks, without gradients.
double ValidationLoss(const TrainConfig& config, const TorchDenoiser& net,
                      const ValidationWindows& val) {
  torch::NoGradGuard no_grad;
  const int64_t count = val.input.size(0);
  constexpr int64_t kChunk = 512;
  double sum = 0.0;
  for (int64_t first = 0; first < count; first += kChunk) {
    const int64_t n = std::min(kChunk, count - first);
    const torch::Tensor loss = LossTensor(config.loss, net.Forward(val.input.narrow(0, first, n)),
                                          val.target.narrow(0, first, n),
                                          val.root.narrow(0, first, n));
    sum += loss.item<double>() * static_cast<double>(n);
  }
  return sum / static_cast<double>(std::max<int64_t>(1, count));
}

// The model to train and the trainer's state: the checkpoint's (--resume, when it exists; its
// archive is kept in *resume_archive for the optimizer), the initial model's (fine-tuning) or
// a new network with the training data's normalisation.
void StartModel(const TrainConfig& config, const MotionSet& train, const WindowSampler& sampler,
                const LogFn& log, DenoiserModel* model, TrainerState* state,
                torch::serialize::InputArchive* resume_archive) {
  const ChannelLayout& layout = train.layout();
  const int T = config.windows.window;
  const Representation rep = config.representation;
  if (config.resume && std::filesystem::exists(config.checkpoint)) {
    try {
      resume_archive->load_from(config.checkpoint);
    } catch (const c10::Error&) {
      throw InputError(config.checkpoint, "not a training checkpoint");
    }
    *model = ReadModel(*resume_archive, config.checkpoint);
    c10::IValue value;
    if (!resume_archive->try_read("trainer_state", value) || !value.isString()) {
      throw InputError(config.checkpoint, "checkpoint lacks the trainer state");
    }
    *state = TrainerState::FromJson(json::parse(value.toStringRef()));
    model->CheckLayout(layout, config.checkpoint);
    log("resuming from " + config.checkpoint + " after epoch " +
        std::to_string(state->epochs_done));
  } else if (!config.init_model.empty()) {
    *model = DenoiserModel::Load(config.init_model);
    model->CheckLayout(layout, config.init_model);
    if (model->info().window != T || model->info().representation != rep ||
        model->info().relative_input != config.relative_input ||
        model->info().pose_context != config.pose_context) {
      throw InputError(config.init_model,
                       "its window, representation or input differ from the training's");
    }
    state->lr = config.lr;
    log("fine-tuning " + config.init_model);
  } else {
    ModelInfo info;
    info.net = config.net;
    info.representation = rep;
    info.window = T;
    info.fps = 1.0 / train.frame_time_s();
    info.layout_signature = layout.Signature();
    info.num_joints = layout.num_joints();
    info.relative_input = config.relative_input;
    info.pose_context = config.pose_context;
    info.base_sigma_frames = config.base_sigma_frames;
    info.max_correction = static_cast<float>(
        rep == Representation::kRot6d ? config.max_correction_deg * M_PI / 180.0
                                      : config.max_correction_deg);
    Normalisation(sampler, layout, rep, T, config.seed, config.threads, config.samples_per_epoch,
                  &info.feature_mean, &info.feature_std, &info.relative_std);
    *model = DenoiserModel::Create(info, config.seed);
    state->lr = config.lr;
  }
}

// Samples of the whole run so far and when it started: the progress callback's rate and ETA.
struct RunClock {
  Clock::time_point start = Clock::now();
  int64_t samples = 0;
};

struct EpochLoss {
  double sum = 0.0;  // loss times samples, over the epoch's batches
  int64_t samples = 0;
};

// One epoch of optimizer steps over config.samples_per_epoch fresh noisy windows. Batches are
// made one step ahead on a background thread while libtorch computes.
EpochLoss TrainEpoch(const TrainConfig& config, const WindowSampler& sampler,
                     const ChannelLayout& layout, int epoch, const ModelInfo& info,
                     TorchDenoiser& net, torch::optim::Adam& optimizer,
                     const TrainCallbacks& callbacks, RunClock* run) {
  const int T = config.windows.window;
  const int steps = (config.samples_per_epoch + config.batch - 1) / config.batch;
  EpochLoss epoch_loss;
  double running = 0.0;
  Batch batches[2];
  auto make = [&](int step) {
    const int n = std::min(config.batch, config.samples_per_epoch - step * config.batch);
    MakeBatch(sampler, layout, config.representation, T, config.seed, static_cast<uint64_t>(epoch),
              static_cast<int64_t>(step) * config.batch, n, 1, &batches[step % 2]);
  };
  make(0);
  for (int step = 0; step < steps; ++step) {
    std::future<void> next;
    if (step + 1 < steps) next = std::async(std::launch::async, make, step + 1);
    const int n = std::min(config.batch, config.samples_per_epoch - step * config.batch);
    Batch& batch = batches[step % 2];
    const int64_t F = info.num_features();
    const torch::Tensor x = torch::from_blob(batch.input.data(), {n, T, F}, torch::kFloat32);
    const torch::Tensor y = torch::from_blob(batch.target.data(), {n, T, F}, torch::kFloat32);
    const torch::Tensor root =
        torch::from_blob(batch.root_offset.data(), {n, T, 3}, torch::kFloat32);
    const torch::Tensor loss = LossTensor(config.loss, net.Forward(x), y, root);
    optimizer.zero_grad();
    loss.backward();
    optimizer.step();
    if (next.valid()) next.get();
    const double l = loss.item<double>();
    epoch_loss.sum += l * n;
    epoch_loss.samples += n;
    run->samples += n;
    running = step == 0 ? l : 0.95 * running + 0.05 * l;
    if (callbacks.progress) {
      TrainProgress p;
      p.epoch = epoch + 1;
      p.epochs = config.epochs;
      p.samples = epoch_loss.samples;
      p.samples_per_epoch = config.samples_per_epoch;
      p.samples_per_s = run->samples / std::max(1e-9, Seconds(run->start));
      const double remaining =
          static_cast<double>(config.epochs - epoch) * config.samples_per_epoch -
          epoch_loss.samples;
      p.eta_s = remaining / std::max(1e-9, p.samples_per_s);
      p.running_loss = running;
      callbacks.progress(p);
    }
  }
  return epoch_loss;
}

// The best model's training record: the caller's record, the run's settings and this epoch's
// validation.
json ModelRecord(const json& record, const TrainConfig& config, const MotionSet& train,
                 const MotionSet& dev, const EpochStats& stats, const TrainerState& state) {
  json r = record;
  r["seed"] = config.seed;
  r["loss"] = config.loss_name;
  r["alpha"] = config.loss.alpha;
  r["beta"] = config.loss.beta;
  r["epochs_planned"] = config.epochs;
  r["epoch"] = stats.epoch;
  r["samples_per_epoch"] = config.samples_per_epoch;
  r["batch"] = config.batch;
  r["lr"] = config.lr;
  r["window"] = config.windows.window;
  r["input"] = !config.relative_input ? "absolute" : config.pose_context ? "relative" : "relative-only";
  r["max_correction_deg"] = config.max_correction_deg;
  r["loss_weights"] = config.weight_by_reach ? "reach" : "uniform";
  r["position_weight"] = config.position_weight;
  if (!config.loss_lookaheads.empty()) r["loss_lookaheads"] = config.loss_lookaheads;
  r["base_sigma_frames"] = config.base_sigma_frames;
  r["noise"] = {{"random", RandomNoiseName(config.windows.noise.random)},
                {"sigma_max_deg", config.windows.noise.sigma_max_deg},
                {"spikes", config.windows.noise.spikes}};
  r["train_files"] = train.clips().size();
  r["dev_files"] = dev.clips().size();
  r["val_angle_mse"] = stats.val_angle_mse;
  r["val_angle_rmse_deg"] = std::sqrt(stats.val_angle_mse);
  r["val_loss"] = stats.val_loss;
  r["selected_by"] = config.select_by_loss ? "loss" : "angle";
  r["train_samples_per_s"] = state.samples / std::max(1e-9, state.train_seconds);
  return r;
}

void AppendCsvRow(const std::string& path, const EpochStats& stats, const TrainerState& state) {
  std::ofstream csv(path, std::ios::app);
  csv << stats.epoch << ',' << stats.train_loss << ',' << stats.val_angle_mse << ','
      << std::sqrt(stats.val_angle_mse) << ',' << stats.lr << ',' << state.samples << ','
      << stats.samples_per_s << ',' << stats.seconds << ',' << stats.val_loss << '\n';
}

// The model, the optimizer and the trainer's state, for --resume.
void SaveCheckpoint(const DenoiserModel& model, torch::optim::Adam& optimizer,
                    const TrainerState& state, const std::string& path) {
  torch::serialize::OutputArchive archive;
  WriteModel(model, archive);
  torch::serialize::OutputArchive opt_archive;
  optimizer.save(opt_archive);
  archive.write("optimizer", opt_archive);
  archive.write("trainer_state", c10::IValue(state.ToJson().dump()));
  SaveAtomically(archive, path);
}

}  // namespace

TrainResult TorchTrain(const TrainConfig& config, const MotionSet& train, const MotionSet& dev,
                       const TrainCallbacks& callbacks) {
  config.Check();
  const LogFn log = [&](const std::string& line) {
    if (callbacks.log) callbacks.log(line);
  };
  const ChannelLayout& layout = train.layout();
  if (dev.layout().Signature() != layout.Signature())
    throw InputError("train", "dev and train skeletons differ");
  SetTorchThreads(config.threads);

  const WindowSampler sampler(train, config.windows);
  const ValidationWindows val = MakeValidationWindows(config, dev);

  DenoiserModel model;
  TrainerState state;
  torch::serialize::InputArchive resume_archive;
  StartModel(config, train, sampler, log, &model, &state, &resume_archive);
  TorchDenoiser& net = TorchNetOf(model);
  torch::optim::Adam optimizer(net.net->parameters(), torch::optim::AdamOptions(state.lr));
  const bool resumed = config.resume && state.epochs_done > 0;
  if (resumed) {
    torch::serialize::InputArchive opt_archive;
    if (!resume_archive.try_read("optimizer", opt_archive))
      throw InputError(config.checkpoint, "checkpoint lacks the optimizer");
    optimizer.load(opt_archive);
    SetLr(optimizer, state.lr);
  }

  TrainResult result;
  result.parameters = model.num_parameters();
  result.flops_per_window = model.flops_per_window();
  log("model: " + ArchName(model.info().net.arch) + ", " + std::to_string(result.parameters) +
      " parameters, " + std::to_string(result.flops_per_window / 1e6) +
      " MFLOP per window; train " + std::to_string(train.clips().size()) + " files (" +
      std::to_string(sampler.num_windows()) + " windows), dev " +
      std::to_string(dev.clips().size()) + " files");

  if (!config.log_csv.empty() && !resumed) {
    std::ofstream csv(config.log_csv);
    if (!csv) throw InputError(config.log_csv, "cannot write");
    csv << "epoch,train_loss,val_angle_mse,val_angle_rmse_deg,lr,samples,samples_per_s,seconds,"
           "val_loss\n";
  }
  const json record = json::parse(config.training_record.empty() ? "{}" : config.training_record);

  RunClock run;
  for (int epoch = state.epochs_done; epoch < config.epochs; ++epoch) {
    const Clock::time_point epoch_start = Clock::now();
    net.net->train();
    const EpochLoss loss =
        TrainEpoch(config, sampler, layout, epoch, model.info(), net, optimizer, callbacks, &run);
    const double train_seconds = Seconds(epoch_start);
    net.net->eval();
    EpochStats stats;
    stats.epoch = epoch + 1;
    stats.train_loss = loss.sum / std::max<int64_t>(1, loss.samples);
    stats.val_angle_mse =
        WindowAngleMse(model, layout, val.noisy.data(), val.clean.data(), config.val_windows);
    stats.val_loss = ValidationLoss(config, net, val);
    stats.lr = state.lr;
    stats.samples_per_s = loss.samples / std::max(1e-9, train_seconds);
    stats.seconds = Seconds(epoch_start);
    state.samples += loss.samples;
    state.train_seconds += train_seconds;
    state.epochs_done = epoch + 1;
    const double figure = config.select_by_loss ? stats.val_loss : stats.val_angle_mse;
    stats.improved = figure < state.best_val;
    if (stats.improved) {
      state.best_val = figure;
      state.best_val_angle_mse = stats.val_angle_mse;
      state.best_val_loss = stats.val_loss;
      state.best_epoch = epoch + 1;
      state.bad_epochs = 0;
    } else {
      ++state.bad_epochs;
    }
    if (stats.improved && !config.out.empty()) {
      model.set_training_json(ModelRecord(record, config, train, dev, stats, state).dump());
      model.Save(config.out);
    }
    if (!config.log_csv.empty()) AppendCsvRow(config.log_csv, stats, state);
    if (callbacks.epoch) callbacks.epoch(stats);
    if (config.lr_plateau > 0 && state.bad_epochs > 0 &&
        state.bad_epochs % config.lr_plateau == 0) {
      state.lr *= 0.5;
      SetLr(optimizer, state.lr);
      log("validation has not improved for " + std::to_string(state.bad_epochs) + " epochs: lr " +
          std::to_string(state.lr));
    }
    if (!config.checkpoint.empty()) SaveCheckpoint(model, optimizer, state, config.checkpoint);
    if (config.patience > 0 && state.bad_epochs >= config.patience) {
      log("validation has not improved for " + std::to_string(config.patience) +
          " epochs: stopping");
      break;
    }
  }
  result.epochs_run = state.epochs_done;
  result.best_epoch = state.best_epoch;
  result.best_val_angle_mse = state.best_val_angle_mse;
  result.best_val_loss = state.best_val_loss;
  result.samples_per_s = state.samples / std::max(1e-9, state.train_seconds);
  return result;
}

}  // namespace mocap
