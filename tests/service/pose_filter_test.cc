#include "service/pose_filter.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "ik/bvh.h"
#include "ik/input_error.h"
#include "tests/ik/test_paths.h"

namespace mocap {
namespace {

TEST(PoseFilter, NoneDelaysByTheLookaheadAndFlushes) {
  const Bvh bvh = ReadBvh(test::DataPath("bvh/tiny.bvh"));
  FilterConfig config;
  config.kind = "none";
  config.lookahead = 2;
  auto filter = MakePoseFilter(config, bvh.skeleton, 30);
  const int n = bvh.skeleton.num_channels();
  std::vector<double> in(n), out(n);
  bool valid;
  std::vector<int> emitted;
  for (int f = 0; f < 5; ++f) {
    std::fill(in.begin(), in.end(), f);
    if (filter->Push(in.data(), true, out.data(), &valid))
      emitted.push_back(static_cast<int>(out[0]));
  }
  while (filter->Flush(out.data(), &valid)) emitted.push_back(static_cast<int>(out[0]));
  EXPECT_EQ(emitted, (std::vector<int>{0, 1, 2, 3, 4}));
}

TEST(PoseFilter, OneEuroReducesNoiseAndHoldsThroughLostFrames) {
  const Bvh bvh = ReadBvh(test::DataPath("bvh/tiny.bvh"));
  FilterConfig config;
  config.kind = "one_euro";
  auto filter = MakePoseFilter(config, bvh.skeleton, 30);
  const int n = bvh.skeleton.num_channels();
  std::mt19937 rng(3);
  std::normal_distribution<double> noise(0.0, 2.0);
  std::vector<double> in(n), out(n);
  bool valid;
  double raw_error = 0, filtered_error = 0;
  for (int f = 0; f < 300; ++f) {
    for (int c = 0; c < n; ++c) in[c] = 10.0 + noise(rng);
    ASSERT_TRUE(filter->Push(in.data(), true, out.data(), &valid));
    if (f < 30) continue;
    for (int c = 0; c < n; ++c) {
      raw_error += std::pow(in[c] - 10.0, 2);
      filtered_error += std::pow(out[c] - 10.0, 2);
    }
  }
  EXPECT_LT(filtered_error, 0.5 * raw_error);
  const std::vector<double> before = out;
  std::fill(in.begin(), in.end(), 1000.0);
  ASSERT_TRUE(filter->Push(in.data(), false, out.data(), &valid));
  EXPECT_FALSE(valid);
  EXPECT_EQ(out, before);  // a lost frame holds the last pose
  config.lookahead = 3;
  EXPECT_THROW(MakePoseFilter(config, bvh.skeleton, 30), InputError);
}

}  // namespace
}  // namespace mocap
