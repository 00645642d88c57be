#include "service/pipeline/stats.h"

#include <gtest/gtest.h>

#include <limits>

#include "service/clock.h"

namespace mocap {
namespace {

TEST(Percentile, NearestRank) {
  std::vector<int64_t> v;
  EXPECT_EQ(Percentile(&v, 50), 0);
  for (int i = 100; i >= 1; --i) v.push_back(i);
  EXPECT_EQ(Percentile(&v, 50), 50);
  EXPECT_EQ(Percentile(&v, 99), 99);
  EXPECT_EQ(Percentile(&v, 100), 100);
  EXPECT_EQ(Percentile(&v, 0), 1);
}

TEST(PipelineStatsCollector, IntervalRatesAndLatencies) {
  PipelineStatsCollector stats;
  stats.CloseInterval(0);
  for (int i = 0; i < 60; ++i) {
    stats.sets.fetch_add(1);
    stats.frames_out.fetch_add(1);
    stats.AddLatency((i + 1) * kNsPerMs);
    stats.AddSolve(2.0, 0.5);
  }
  stats.malformed.fetch_add(3);
  stats.CloseInterval(2 * kNsPerS);
  const pb::PipelineStats s = stats.Stats();
  EXPECT_DOUBLE_EQ(s.fps_in(), 30.0);
  EXPECT_DOUBLE_EQ(s.fps_out(), 30.0);
  EXPECT_EQ(s.latency_p50_ns(), 30 * kNsPerMs);
  EXPECT_EQ(s.latency_p99_ns(), 60 * kNsPerMs);
  EXPECT_DOUBLE_EQ(s.reprojection_error_px(), 2.0);
  EXPECT_DOUBLE_EQ(s.ik_cost(), 0.5);
  EXPECT_EQ(s.malformed_messages(), 3u);
  EXPECT_EQ(s.frames_out(), 60u);
  EXPECT_NE(stats.StatsLine().find("fps in 30.0 out 30.0"), std::string::npos) << stats.StatsLine();
  // An interval without frames reports zero rates, counters stay.
  stats.CloseInterval(3 * kNsPerS);
  EXPECT_DOUBLE_EQ(stats.Stats().fps_out(), 0.0);
  EXPECT_EQ(stats.Stats().frames_out(), 60u);
}

TEST(PipelineStatsCollector, NonFiniteValuesDoNotPullTheAveragesDown) {
  PipelineStatsCollector stats;
  stats.CloseInterval(0);
  stats.AddSolve(2.0, 0.5);
  stats.AddSolve(std::numeric_limits<double>::quiet_NaN(), 0.25);
  stats.AddSolve(4.0, std::numeric_limits<double>::infinity());
  // Before the first interval closes, and after.
  pb::PipelineStats s = stats.Stats(kNsPerS);
  EXPECT_DOUBLE_EQ(s.reprojection_error_px(), 3.0);
  EXPECT_DOUBLE_EQ(s.ik_cost(), 0.375);
  stats.CloseInterval(2 * kNsPerS);
  s = stats.Stats();
  EXPECT_DOUBLE_EQ(s.reprojection_error_px(), 3.0);
  EXPECT_DOUBLE_EQ(s.ik_cost(), 0.375);
  // An interval with nothing finite reports 0, as one with no solves.
  stats.AddSolve(std::numeric_limits<double>::quiet_NaN(), std::numeric_limits<double>::quiet_NaN());
  stats.CloseInterval(3 * kNsPerS);
  EXPECT_DOUBLE_EQ(stats.Stats().reprojection_error_px(), 0.0);
  EXPECT_DOUBLE_EQ(stats.Stats().ik_cost(), 0.0);
}

TEST(PipelineStatsCollector, CameraActivity) {
  PipelineStatsCollector stats;
  const int a = stats.RegisterCamera("a");
  const int b = stats.RegisterCamera("b");
  EXPECT_EQ(stats.RegisterCamera("a"), a);
  EXPECT_EQ(stats.CameraIndex("b"), b);
  EXPECT_EQ(stats.CameraIndex("c"), -1);
  stats.CameraFrame(a, 10 * kNsPerS);
  stats.CameraFrame(b, 8 * kNsPerS);
  stats.CameraUsed(a);
  const auto cams = stats.Cameras(10 * kNsPerS + kNsPerMs, kNsPerS);
  ASSERT_EQ(cams.size(), 2u);
  EXPECT_TRUE(cams[0].active());
  EXPECT_EQ(cams[0].frames_used(), 1u);
  EXPECT_FALSE(cams[1].active());
  EXPECT_EQ(cams[1].last_frame_age_ns(), 2 * kNsPerS + kNsPerMs);
}

}  // namespace
}  // namespace mocap
