// Benchmarks of the kinematics stage: BVH parsing, forward kinematics and IK per frame.
//
//   ninja -C build ik_bench && build/bench/ik_bench
//
// IK per frame: the 22-joint skeleton of the shared dataset, 26 HALPE keypoints with
// Gaussian noise (1 and 2 cm per axis, fixed seed), a real clip (data/clips/walk_normal.bvh,
// then wave_both_hands.bvh) played forward and backward so every frame is warm-started from
// its neighbour. Besides the mean that Google Benchmark reports, each run reports the median
// and 99th percentile of the single solves and their ratio to the target (median 1 ms,
// p99 3 ms on one core): median_vs_target <= 1 and p99_vs_target <= 1 meet it. The same
// percentiles of the thread's CPU time (*_cpu_ms) leave out time the thread was preempted,
// for a loaded machine.
#include <benchmark/benchmark.h>

#include <time.h>

#include <chrono>

#include "ik/bvh.h"
#include "ik/fk.h"
#include "ik/ik_eval.h"
#include "ik/ik_solver.h"
#include "ik/keypoint_map.h"
#include "tests/ik/test_paths.h"

namespace mocap {
namespace {

double ThreadCpuSeconds() {
  timespec t;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return t.tv_sec + 1e-9 * t.tv_nsec;
}

void BM_ParseBvh(benchmark::State& state) {
  const std::string text = ReadFileText(test::DataPath("bvh/walk_turn_left_90f.bvh"));
  for (auto _ : state) {
    Bvh bvh = ParseBvh(text, "walk_turn_left_90f.bvh");
    benchmark::DoNotOptimize(bvh.motion.values.data());
  }
  state.SetBytesProcessed(static_cast<int64_t>(state.iterations()) * text.size());
}
BENCHMARK(BM_ParseBvh);

void BM_ForwardKinematics(benchmark::State& state) {
  const Bvh bvh = ReadBvh(test::ShippedDataPath("clips/walk_normal.bvh"));
  LocalPose local;
  WorldPose world;
  int f = 0;
  for (auto _ : state) {
    LocalPoseFromChannels(bvh.skeleton, bvh.motion.frame(f), &local);
    ForwardKinematics(bvh.skeleton, local, &world);
    benchmark::DoNotOptimize(world.position.data());
    f = (f + 1) % bvh.motion.num_frames;
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_ForwardKinematics);

// Frames in ping-pong order: 0, 1, ..., n-1, n-2, ..., 1, 0, 1, ...
int PingPong(int64_t i, int n) {
  const int64_t period = 2 * (n - 1);
  const int64_t k = i % period;
  return static_cast<int>(k < n ? k : period - k);
}

void BM_IkSolveWarm(benchmark::State& state) {
  const char* clip = state.range(1) == 0 ? "clips/walk_normal.bvh" : "clips/wave_both_hands.bvh";
  const Bvh bvh = ReadBvh(test::ShippedDataPath(clip));
  const KeypointMap map = LoadKeypointMap(
      test::ShippedDataPath("keypoint_maps/bandai_namco_halpe26.yaml"), bvh.skeleton);
  SyntheticKeypointOptions synthetic;
  synthetic.noise_m = 0.01 * state.range(0);
  synthetic.seed = 42;
  std::vector<Eigen::Vector3d> keypoints;
  std::vector<double> weights;
  SynthesizeKeypoints(bvh.skeleton, bvh.motion, map, synthetic, &keypoints, &weights);
  IkSolver solver(bvh.skeleton, map);
  const size_t n = map.bindings.size();
  std::vector<double> out(bvh.skeleton.num_channels());
  auto solve = [&](int f) {
    return solver.Solve(Span<const Eigen::Vector3d>(keypoints.data() + f * n, n),
                        Span<const double>(weights.data() + f * n, n), out);
  };
  solve(0);  // the initialisation is not what this measures
  std::vector<double> times_s, cpu_times_s;
  times_s.reserve(1 << 16);
  cpu_times_s.reserve(1 << 16);
  int64_t i = 1, failed = 0;
  double iterations = 0;
  for (auto _ : state) {
    const int f = PingPong(i++, bvh.motion.num_frames);
    const auto start = std::chrono::steady_clock::now();
    const double cpu_start = ThreadCpuSeconds();
    const IkResult r = solve(f);
    cpu_times_s.push_back(ThreadCpuSeconds() - cpu_start);
    times_s.push_back(
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count());
    failed += r.status != IkStatus::kOk;
    iterations += r.iterations;
  }
  const double median_ms = Quantile(times_s, 0.5) * 1e3, p99_ms = Quantile(times_s, 0.99) * 1e3;
  state.counters["median_ms"] = median_ms;
  state.counters["p99_ms"] = p99_ms;
  state.counters["median_vs_target"] = median_ms / 1.0;
  state.counters["p99_vs_target"] = p99_ms / 3.0;
  state.counters["median_cpu_ms"] = Quantile(cpu_times_s, 0.5) * 1e3;
  state.counters["p99_cpu_ms"] = Quantile(cpu_times_s, 0.99) * 1e3;
  state.counters["lm_steps"] = iterations / state.iterations();
  state.counters["failed"] = static_cast<double>(failed);
  state.SetLabel(std::string(clip) + ", " + std::to_string(state.range(0)) + " cm noise");
}
BENCHMARK(BM_IkSolveWarm)->Args({1, 0})->Args({2, 0})->Args({2, 1})->Unit(benchmark::kMicrosecond);

// Every frame from scratch (rigid fit + alignment + a long solve): a re-acquisition.
void BM_IkSolveCold(benchmark::State& state) {
  const Bvh bvh = ReadBvh(test::ShippedDataPath("clips/walk_normal.bvh"));
  const KeypointMap map = LoadKeypointMap(
      test::ShippedDataPath("keypoint_maps/bandai_namco_halpe26.yaml"), bvh.skeleton);
  std::vector<Eigen::Vector3d> keypoints;
  std::vector<double> weights;
  SynthesizeKeypoints(bvh.skeleton, bvh.motion, map, {0.015, 0.0, 7}, &keypoints, &weights);
  IkSolver solver(bvh.skeleton, map);
  const size_t n = map.bindings.size();
  std::vector<double> out(bvh.skeleton.num_channels());
  int f = 0;
  for (auto _ : state) {
    solver.Reset();
    solver.Solve(Span<const Eigen::Vector3d>(keypoints.data() + f * n, n),
                 Span<const double>(weights.data() + f * n, n), out);
    f = (f + 7) % bvh.motion.num_frames;
  }
}
BENCHMARK(BM_IkSolveCold)->Unit(benchmark::kMicrosecond);

}  // namespace
}  // namespace mocap

BENCHMARK_MAIN();
