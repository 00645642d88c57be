// Per-frame cost of streaming denoising: the network (shipped model when present, else a
// fresh network of the default configuration: same cost) for 1..16 subjects, and the
// classical filters; and one forward pass of the same network through FastNet (the
// libtorch-free engine streaming uses) and through libtorch, window for window.
// Single-threaded (libtorch intra-op threads = 1), as in the daemon.
#include <benchmark/benchmark.h>

#include <cmath>
#include <filesystem>
#include <memory>
#include <random>

#include "denoise/model.h"
#include "denoise/streaming_denoiser.h"
#include "ik/bvh.h"

namespace mocap {
namespace {

const Bvh& Clip() {
  static const Bvh bvh = ReadBvh(std::string(MOCAP_DATA_DIR) + "/clips/walk_normal.bvh");
  return bvh;
}

std::shared_ptr<const DenoiserModel> Model() {
  static std::shared_ptr<const DenoiserModel> model = [] {
    const std::string path = std::string(MOCAP_MODELS_DIR) + "/default.pt";
    if (std::filesystem::exists(path))
      return std::make_shared<const DenoiserModel>(DenoiserModel::Load(path));
    const ChannelLayout layout = ChannelLayout::FromSkeleton(Clip().skeleton);
    ModelInfo info;
    info.net = NetConfig::Default(Arch::kUnet1d);
    info.num_joints = layout.num_joints();
    info.layout_signature = layout.Signature();
    return std::make_shared<const DenoiserModel>(DenoiserModel::Create(info, 1));
  }();
  return model;
}

void Stream(benchmark::State& state, const StreamingConfig& config,
            std::shared_ptr<const DenoiserModel> model) {
  const Bvh& bvh = Clip();
  const int subjects = static_cast<int>(state.range(0));
  StreamingConfig c = config;
  c.max_subjects = subjects;
  StreamingDenoiser denoiser(bvh.skeleton, c, model);
  std::vector<std::vector<double>> out(subjects, std::vector<double>(bvh.motion.num_channels));
  std::vector<StreamInput> inputs(subjects);
  std::vector<StreamOutput> outputs(subjects);
  for (int s = 0; s < subjects; ++s) outputs[s].channels = out[s].data();
  int t = 0;
  for (auto _ : state) {
    for (int s = 0; s < subjects; ++s) {
      inputs[s].kind = StreamInputKind::kFrame;
      inputs[s].channels = bvh.motion.frame((t + 7 * s) % bvh.motion.num_frames);
    }
    denoiser.Push(inputs, outputs);
    benchmark::DoNotOptimize(out[0][0]);
    ++t;
  }
  // CPU seconds per subject-frame (Google Benchmark prints it with a unit, e.g. "312us"); CPU
  // time, not wall time, so a machine shared with other work does not inflate it.
  state.counters["per_subject_frame"] =
      benchmark::Counter(static_cast<double>(state.iterations()) * subjects,
                         benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
}

void BM_StreamModel(benchmark::State& state) {
  SetTorchThreads(1);
  StreamingConfig config;
  config.lookahead = static_cast<int>(state.range(1));
  Stream(state, config, Model());
}
BENCHMARK(BM_StreamModel)
    ->ArgsProduct({{1, 4, 16}, {0, 8}})
    ->ArgNames({"subjects", "lookahead"})
    ->UseRealTime();

// One subject at another rate than the model's, with the lookahead of equal time (133 ms: 4
// frames at 30 fps, 7 at 50, 16 at 120): the cost per frame must not grow with the rate.
void BM_StreamModelAtRate(benchmark::State& state) {
  SetTorchThreads(1);
  StreamingConfig config;
  config.fps = static_cast<double>(state.range(1));
  config.lookahead = static_cast<int>(std::lround(4 * config.fps / 30));
  Stream(state, config, Model());
}
BENCHMARK(BM_StreamModelAtRate)
    ->ArgsProduct({{1}, {30, 50, 120}})
    ->ArgNames({"subjects", "fps"})
    ->UseRealTime();

// One forward pass over `batch` windows of the same model and input: arg 0 = engine (0:
// FastNet, DenoiserModel::Engine::kAuto; 1: libtorch, kTorch), arg 1 = windows per call.
void BM_NetworkForward(benchmark::State& state) {
  SetTorchThreads(1);
  const std::shared_ptr<const DenoiserModel> model = Model();
  const DenoiserModel::Engine engine =
      state.range(0) == 0 ? DenoiserModel::Engine::kAuto : DenoiserModel::Engine::kTorch;
  const int batch = static_cast<int>(state.range(1));
  const ModelInfo& info = model->info();
  const int F = info.num_features(), T = info.window;
  std::mt19937_64 rng(1);
  std::normal_distribution<float> normal(0.0f, 1.0f);
  std::vector<float> in(static_cast<size_t>(batch) * T * F), out(in.size());
  for (size_t i = 0; i < in.size(); ++i) {
    const int f = static_cast<int>(i % F);
    in[i] = info.feature_mean.empty() ? normal(rng)
                                      : info.feature_mean[f] + info.feature_std[f] * normal(rng);
  }
  model->Run(in.data(), batch, out.data(), engine);  // FastNet is built at first use
  for (auto _ : state) {
    model->Run(in.data(), batch, out.data(), engine);
    benchmark::DoNotOptimize(out.data());
  }
  state.SetItemsProcessed(state.iterations() * batch);
  state.counters["per_window"] =
      benchmark::Counter(static_cast<double>(state.iterations()) * batch,
                         benchmark::Counter::kIsRate | benchmark::Counter::kInvert);
  state.counters["GFLOPs"] = benchmark::Counter(
      static_cast<double>(state.iterations()) * batch * model->flops_per_window() / 1e9,
      benchmark::Counter::kIsRate);
}
BENCHMARK(BM_NetworkForward)->ArgsProduct({{0, 1}, {1, 16}})->ArgNames({"torch", "windows"});

void BM_StreamFilter(benchmark::State& state) {
  StreamingConfig config;
  config.backend = StreamingConfig::Backend::kFilter;
  config.filter.kind = static_cast<FilterKind>(state.range(1));
  config.filter.past = 8;
  config.lookahead = 8;
  Stream(state, config, nullptr);
}
BENCHMARK(BM_StreamFilter)
    ->ArgsProduct(
        {{1},
         {static_cast<int>(FilterKind::kOneEuro), static_cast<int>(FilterKind::kButterworth),
          static_cast<int>(FilterKind::kSavgol), static_cast<int>(FilterKind::kGaussian)}})
    ->ArgNames({"subjects", "filter"});

}  // namespace
}  // namespace mocap

BENCHMARK_MAIN();
