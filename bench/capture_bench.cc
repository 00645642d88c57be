// Capture benchmarks: triangulation per frame (26 HALPE keypoints x 8 cameras, one core) and
// the synthetic rig's frames per second. Frames come from the synthetic rig playing the
// bundled clip data/clips/walk_normal.bvh with a fixed seed, so runs are comparable.
//
//   taskset -c 0 build/bench/capture_bench --benchmark_repetitions=10
//       --benchmark_report_aggregates_only=true   (one command line)
#include <benchmark/benchmark.h>

#include <algorithm>
#include <vector>

#include "capture/synthetic_rig.h"
#include "capture/triangulation.h"

namespace mocap {
namespace {

struct Recorded {
  Rig rig;
  std::vector<FrameSet> sets;
  std::vector<std::vector<Eigen::Vector3d>> truth;
};

// One pass of the clip (195 frames) through the synthetic rig.
Recorded Record(const SynthNoiseConfig& noise) {
  SyntheticRigConfig config;
  config.noise = noise;
  config.seed = 2024;
  SyntheticRig rig = SyntheticRig::Default(MOCAP_DATA_DIR, config);
  Recorded r;
  r.rig = rig.rig();
  SynthFrame f;
  for (int i = 0; i < rig.clip_frames(); ++i) {
    rig.Next(&f);
    FrameSet set;
    set.frame_number = f.frame_number;
    set.capture_time_ns = f.capture_time_ns;
    set.views = f.views;
    set.present = f.delivered;
    set.num_present = static_cast<int>(std::count(f.delivered.begin(), f.delivered.end(), 1));
    r.sets.push_back(std::move(set));
    r.truth.push_back(f.keypoints_m);
  }
  return r;
}

void Triangulate(benchmark::State& state, const SynthNoiseConfig& noise) {
  const Recorded r = Record(noise);
  Triangulator t(r.rig, Halpe26());
  KeypointFrame3D out;
  size_t i = 0;
  for (auto _ : state) {
    t.Triangulate(r.sets[i], &out);
    benchmark::DoNotOptimize(out.keypoints.data());
    i = (i + 1) % r.sets.size();
  }
  state.SetItemsProcessed(state.iterations());
  // Quality on the same frames (not timed): error against the ground truth.
  Triangulator fresh(r.rig, Halpe26());
  std::vector<double> errors_mm;
  int64_t valid = 0, total = 0;
  for (size_t f = 0; f < r.sets.size(); ++f) {
    fresh.Triangulate(r.sets[f], &out);
    for (size_t k = 0; k < out.keypoints.size(); ++k) {
      ++total;
      if (!out.keypoints[k].valid()) continue;
      ++valid;
      errors_mm.push_back(1000.0 * (out.keypoints[k].position_m - r.truth[f][k]).norm());
    }
  }
  std::sort(errors_mm.begin(), errors_mm.end());
  state.counters["median_err_mm"] = errors_mm[errors_mm.size() / 2];
  state.counters["p99_err_mm"] = errors_mm[errors_mm.size() * 99 / 100];
  state.counters["max_err_mm"] = errors_mm.back();
  state.counters["valid_pct"] = 100.0 * valid / total;
  state.counters["views_rejected_per_frame"] =
      static_cast<double>(fresh.stats().views_rejected) / static_cast<double>(r.sets.size());
}

// 26 keypoints x 8 cameras, 1 px noise, no outliers: the common case.
void BM_TriangulateFrame_1pxNoise(benchmark::State& state) {
  SynthNoiseConfig noise = SynthNoiseConfig::None();
  noise.pixel_sigma_px = 1.0;
  noise.sigma_spread = 0.3;
  Triangulate(state, noise);
}
BENCHMARK(BM_TriangulateFrame_1pxNoise);

// The synthetic rig's default noise: dropouts, swaps, mis-association spikes, frame drops
// (outlier views rejected per keypoint).
void BM_TriangulateFrame_DefaultNoise(benchmark::State& state) {
  Triangulate(state, SynthNoiseConfig{});
}
BENCHMARK(BM_TriangulateFrame_DefaultNoise);

// Heavy outliers: spikes 5x as often, swaps 10x.
void BM_TriangulateFrame_HeavyOutliers(benchmark::State& state) {
  SynthNoiseConfig noise;
  noise.spike_rate = 0.1;
  noise.max_spike_views = 3;
  noise.swap_prob = 0.03;
  Triangulate(state, noise);
}
BENCHMARK(BM_TriangulateFrame_HeavyOutliers);

// The synthetic rig itself: frames (8 views each) per second, default noise.
void BM_SyntheticRigFrame(benchmark::State& state) {
  SyntheticRigConfig config;
  config.ring.num_cameras = static_cast<int>(state.range(0));
  SyntheticRig rig = SyntheticRig::Default(MOCAP_DATA_DIR, config);
  SynthFrame f;
  for (auto _ : state) {
    rig.Next(&f);
    benchmark::DoNotOptimize(f.views.data());
  }
  state.SetItemsProcessed(state.iterations());
}
BENCHMARK(BM_SyntheticRigFrame)->Arg(8)->Arg(16);

}  // namespace
}  // namespace mocap

BENCHMARK_MAIN();
