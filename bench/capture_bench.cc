// Capture benchmarks: triangulation per frame (26 HALPE keypoints x 8 cameras, one core), the
// DLT's 4x4 eigen-solve (SolveDltNormal against Eigen's SelfAdjointEigenSolver) and the
// synthetic rig's frames per second. Frames come from the synthetic rig playing the
// bundled clip data/clips/walk_normal.bvh with a fixed seed, so runs are comparable.
//
//   taskset -c 0 build/bench/capture_bench --benchmark_repetitions=10
//       --benchmark_report_aggregates_only=true   (one command line)
#include <benchmark/benchmark.h>

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <random>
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

// DLT normal matrices of one point: `views` cameras of `rig` (weights as the confidences of a
// detector), noise_px of pixel noise at f = 1000 px. 1024 of them, fixed seed.
std::vector<Eigen::Matrix4d> NormalMatrices(const Rig& rig, int views, double noise_px) {
  std::mt19937_64 rng(7);
  std::normal_distribution<double> n(0.0, 1.0);
  std::vector<Eigen::Matrix4d> normals;
  while (normals.size() < 1024) {
    const Eigen::Vector3d X(0.5 * n(rng), 1.0 + 0.5 * n(rng), 0.5 * n(rng));
    Eigen::Matrix4d M = Eigen::Matrix4d::Zero();
    bool in_front = true;
    for (int v = 0; v < views; ++v) {
      const Camera& c = rig.cameras[(normals.size() + v) % rig.size()];
      Eigen::Matrix<double, 3, 4> P;
      P << c.Rotation(), c.translation_m;
      const Eigen::Vector3d q = P.leftCols<3>() * X + P.col(3);
      in_front = in_front && q.z() > 0.5;
      const Eigen::Vector2d x =
          q.head<2>() / q.z() + noise_px / 1000.0 * Eigen::Vector2d(n(rng), n(rng));
      const double w = std::min(1.0, 0.5 + 0.3 * std::abs(n(rng)));
      const Eigen::Matrix<double, 1, 4> r1 = x.x() * P.row(2) - P.row(0);
      const Eigen::Matrix<double, 1, 4> r2 = x.y() * P.row(2) - P.row(1);
      M += w * w * (r1.transpose() * r1 + r2.transpose() * r2);
    }
    if (in_front) normals.push_back(M);
  }
  return normals;
}

// Two cameras 20 cm apart, 3 m in front of (0, 1, 0), looking along +Z.
Rig StereoBar() {
  Rig rig;
  for (double x : {-0.1, 0.1}) {
    Camera c;
    c.width = 1920;
    c.height = 1080;
    c.fx = c.fy = 1000.0;
    c.cx = 959.5;
    c.cy = 539.5;
    c.translation_m = -Eigen::Vector3d(x, 1.0, -3.0);
    rig.cameras.push_back(c);
  }
  return rig;
}

Rig RingRig() {
  RingRigConfig config;
  config.radius_m = 4.5;
  return MakeRingRig(config);
}

bool SolveWithEigen(const Eigen::Matrix4d& normal, Eigen::Vector3d* point) {
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix4d> solver(normal);
  const Eigen::Vector4d v = solver.eigenvectors().col(0);
  if (!(std::abs(v[3]) > 1e-12 * v.head<3>().norm())) return false;
  *point = v.head<3>() / v[3];
  return point->allFinite();
}

// Per solve: arg 0 = geometry (0: 8-camera ring, all 8 views, 2 px; 1: stereo bar, 2 px;
// 2: stereo bar, 30 px, where SolveDltNormal often falls back to the eigensolver).
std::vector<Eigen::Matrix4d> DltCase(int geometry) {
  switch (geometry) {
    case 0:
      return NormalMatrices(RingRig(), 8, 2.0);
    case 1:
      return NormalMatrices(StereoBar(), 2, 2.0);
    default:
      return NormalMatrices(StereoBar(), 2, 30.0);
  }
}

template <bool (*Solve)(const Eigen::Matrix4d&, Eigen::Vector3d*)>
void DltSolve(benchmark::State& state) {
  const std::vector<Eigen::Matrix4d> normals = DltCase(static_cast<int>(state.range(0)));
  Eigen::Vector3d point;
  size_t i = 0;
  for (auto _ : state) {
    benchmark::DoNotOptimize(Solve(normals[i], &point));
    benchmark::DoNotOptimize(point.data());
    i = (i + 1) & 1023;
  }
  state.SetItemsProcessed(state.iterations());
  // How far the answers are from Eigen's (not timed), metres.
  double worst = 0.0;
  for (const Eigen::Matrix4d& m : normals) {
    Eigen::Vector3d a, b;
    if (Solve(m, &a) && SolveWithEigen(m, &b)) worst = std::max(worst, (a - b).norm());
  }
  state.counters["max_diff_to_eigen_m"] = worst;
}
void BM_DltSolve_Adjugate(benchmark::State& state) { DltSolve<SolveDltNormal>(state); }
void BM_DltSolve_EigenSelfAdjoint(benchmark::State& state) { DltSolve<SolveWithEigen>(state); }
BENCHMARK(BM_DltSolve_Adjugate)->ArgName("geometry")->DenseRange(0, 2);
BENCHMARK(BM_DltSolve_EigenSelfAdjoint)->ArgName("geometry")->DenseRange(0, 2);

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
