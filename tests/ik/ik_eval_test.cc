#include "ik/ik_eval.h"

#include <gtest/gtest.h>

#include <cmath>

#include "tests/ik/test_paths.h"

namespace mocap {
namespace {

struct Fixture {
  Bvh bvh = ReadBvh(test::DataPath("bvh/bow_active_30f.bvh"));
  KeypointMap map = LoadKeypointMap(
      test::ShippedDataPath("keypoint_maps/bandai_namco_halpe26.yaml"), bvh.skeleton);
};

TEST(SynthesizeKeypoints, NoiseAndDropoutsFollowTheOptions) {
  const Fixture fx;
  std::vector<Eigen::Vector3d> clean, noisy, again;
  std::vector<double> w_clean, w_noisy, w_again;
  SynthesizeKeypoints(fx.bvh.skeleton, fx.bvh.motion, fx.map, {}, &clean, &w_clean);
  const SyntheticKeypointOptions options{0.02, 0.25, 9};
  SynthesizeKeypoints(fx.bvh.skeleton, fx.bvh.motion, fx.map, options, &noisy, &w_noisy);
  SynthesizeKeypoints(fx.bvh.skeleton, fx.bvh.motion, fx.map, options, &again, &w_again);
  ASSERT_EQ(clean.size(), 26u * fx.bvh.motion.num_frames);
  for (size_t i = 0; i < noisy.size(); ++i) {  // same seed, same keypoints
    if (w_noisy[i] > 0) {
      EXPECT_EQ(noisy[i], again[i]);
    }
  }
  EXPECT_EQ(w_noisy, w_again);
  double sum_sq = 0;
  int present = 0, missing = 0;
  for (size_t i = 0; i < clean.size(); ++i) {
    EXPECT_EQ(w_clean[i], 1.0);
    if (w_noisy[i] == 0) {
      EXPECT_TRUE(std::isnan(noisy[i].x()));
      ++missing;
      continue;
    }
    sum_sq += (noisy[i] - clean[i]).squaredNorm();
    ++present;
  }
  EXPECT_NEAR(std::sqrt(sum_sq / (3 * present)), 0.02, 0.002);
  EXPECT_NEAR(missing / double(clean.size()), 0.25, 0.04);
}

TEST(MeanJointError, ZeroForTheSamePoseAndTheOffsetForAShift) {
  const Fixture fx;
  const Skeleton& s = fx.bvh.skeleton;
  const double* frame = fx.bvh.motion.frame(3);
  EXPECT_NEAR(MeanJointError(s, frame, s, frame), 0.0, 1e-12);
  std::vector<double> shifted(frame, frame + s.num_channels());
  shifted[s.channels(s.Find("Hips")).position[1]] += 5.0;  // every joint below moves 5 cm
  EXPECT_NEAR(MeanJointError(s, shifted.data(), s, frame, s.Find("Hips")), 5.0, 1e-9);
}

TEST(Quantile, InterpolatesBetweenOrderStatistics) {
  EXPECT_EQ(Quantile({}, 0.5), 0.0);
  EXPECT_DOUBLE_EQ(Quantile({3, 1, 2}, 0.5), 2.0);
  EXPECT_DOUBLE_EQ(Quantile({4, 1, 2, 3}, 0.5), 2.5);
  EXPECT_DOUBLE_EQ(Quantile({1, 2, 3, 4, 5}, 1.0), 5.0);
  EXPECT_DOUBLE_EQ(Quantile({1, 2, 3, 4, 5}, 0.0), 1.0);
}

TEST(EvaluateIk, ReportsEveryFrame) {
  const Fixture fx;
  IkOptions options;
  const IkEvaluation e = EvaluateIk(fx.bvh, fx.map, options, {0.01, 0.0, 1});
  EXPECT_EQ(e.frames, fx.bvh.motion.num_frames);
  EXPECT_EQ(e.ok_frames, e.frames);
  EXPECT_EQ(e.initialised_frames, 1);
  EXPECT_EQ(e.solve_time_s.size(), static_cast<size_t>(e.frames));
  EXPECT_GT(e.mpjpe_mean_m, 0.002);
  EXPECT_LT(e.mpjpe_mean_m, 0.016);  // below E|n| = 1.6 cm
  EXPECT_LE(e.mpjpe_mean_m, e.mpjpe_p95_m);
  EXPECT_LE(e.mpjpe_p95_m, e.mpjpe_max_m);
}

}  // namespace
}  // namespace mocap
