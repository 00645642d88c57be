#include "denoise/evaluation.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "ik/input_error.h"
#include "tests/denoise/test_clips.h"

namespace mocap {
namespace {

const MotionSet& Set() {
  static const MotionSet set =
      MotionSet::FromBvh({{"walk.bvh", test::WalkClip()}, {"turn.bvh", test::TurnClip()}});
  return set;
}

TEST(CorruptClips, SameFileSameNoiseWhateverElseIsEvaluated) {
  const NoiseConfig noise = *NoiseConfig::FromPreset("random");
  const std::vector<CorruptedClip> both = CorruptClips(Set(), noise, 5);
  const MotionSet walk_only = MotionSet::FromBvh({{"walk.bvh", test::WalkClip()}});
  const std::vector<CorruptedClip> one = CorruptClips(walk_only, noise, 5);
  EXPECT_EQ(both[0].channels, one[0].channels);
  EXPECT_NE(both[0].channels, CorruptClips(walk_only, noise, 6)[0].channels);
  // Root channels stay clean.
  for (int r : Set().layout().root_channels)
    EXPECT_EQ(both[0].channels[r], test::WalkClip().motion.values[r]);
}

TEST(EvaluateDenoise, ReportsEveryMethodAndLookaheadAsTheIssueSpecifies) {
  EvalConfig config;
  config.noise = *NoiseConfig::FromPreset("paper");
  config.lookaheads = {0, 4};
  config.zero_phase = true;
  config.threads = 2;
  auto model = std::make_shared<const DenoiserModel>(DenoiserModel::Load(test::ShippedModelPath()));
  const EvalReport report = EvaluateDenoise(Set(), config, model);
  // noisy + 4 filters x 2 lookaheads + zero phase + model x 2.
  ASSERT_EQ(report.rows.size(), 1u + 8u + 1u + 2u);
  EXPECT_EQ(report.rows[0].method, "noisy");
  const double noisy = report.rows[0].metrics.angle_rmse_deg;
  EXPECT_GT(noisy, 1.0);
  for (const EvalRow& r : report.rows) {
    EXPECT_TRUE(std::isfinite(r.metrics.angle_rmse_deg) && r.metrics.angle_rmse_deg > 0)
        << r.method;
    EXPECT_GT(r.metrics.spike_angle_rmse_deg, 0.0) << r.method;
    if (r.method == "model" || r.method == "gaussian" || r.method == "butterworth_zero_phase") {
      EXPECT_LT(r.metrics.angle_rmse_deg, noisy) << r.method << " " << r.lookahead;
    }
  }
  const nlohmann::json j = nlohmann::json::parse(report.ToJson());
  EXPECT_EQ(j["data"]["files"], 2);
  EXPECT_EQ(j["data"]["frames"], 195 + 90);
  EXPECT_EQ(j["noise"]["spikes"], true);
  EXPECT_EQ(j["results"].size(), report.rows.size());
  for (const char* key : {"method", "lookahead", "angle_rmse_deg", "geodesic_deg", "mpjpe_mm",
                          "accel_mm", "spike_angle_rmse_deg"}) {
    EXPECT_TRUE(j["results"][0].contains(key)) << key;
  }
  EXPECT_EQ(j["results"].back()["method"], "model");
  EXPECT_EQ(j["results"].back()["lookahead"], 4);
}

TEST(TuneFilters, FindsTheGridsBestAndRoundTripsThroughJson) {
  TuneConfig config;
  config.noise = *NoiseConfig::FromPreset("random");
  config.lookaheads = {0, 2};
  config.filters = {FilterKind::kGaussian, FilterKind::kOneEuro};
  config.zero_phase = false;
  std::vector<TuneRow> rows;
  const TunedFilters tuned = TuneFilters(Set(), config, &rows);
  ASSERT_EQ(rows.size(), 4u);
  // The best of the grid is no worse than any single candidate, e.g. the grid's first.
  const std::vector<CorruptedClip> clips = CorruptClips(Set(), config.noise, config.seed);
  StreamingConfig c;
  c.backend = StreamingConfig::Backend::kFilter;
  c.filter = FilterGrid(FilterKind::kGaussian, 2).front();
  c.lookahead = 2;
  c.max_subjects = 1;
  const double first = RunStreaming(Set(), clips, c, nullptr, 10.0, 1, true).angle_rmse_deg;
  EXPECT_LE(rows[1].angle_rmse_deg, first + 1e-12);
  // One Euro is causal: the same parameters at every lookahead.
  EXPECT_EQ(rows[2].params.min_cutoff_hz, rows[3].params.min_cutoff_hz);
  const std::string path = ::testing::TempDir() + "/tuned.json";
  tuned.Save(path, R"({"note": "test"})");
  const TunedFilters loaded = TunedFilters::Load(path);
  EXPECT_EQ(loaded.Get(FilterKind::kGaussian, 2).sigma_frames,
            tuned.Get(FilterKind::kGaussian, 2).sigma_frames);
  // A lookahead between tuned ones takes the one below.
  EXPECT_EQ(loaded.Get(FilterKind::kGaussian, 1).sigma_frames,
            tuned.Get(FilterKind::kGaussian, 0).sigma_frames);
  EXPECT_TRUE(loaded.Has(FilterKind::kOneEuro));
  EXPECT_FALSE(loaded.Has(FilterKind::kSavgol));
  EXPECT_EQ(loaded.fps, 30.0);  // the clips' rate, written and read back
}

TEST(TunedFilters, AStreamAtAnotherRateGetsTheLookaheadOfEqualTimeInItsFrames) {
  TunedFilters tuned;  // tuned at 30 fps
  FilterParams g;
  g.kind = FilterKind::kGaussian;
  g.sigma_frames = 1.0;
  g.past = 0;
  tuned.Set(FilterKind::kGaussian, 4, g);
  g.sigma_frames = 1.5;
  tuned.Set(FilterKind::kGaussian, 8, g);
  FilterParams sg;
  sg.kind = FilterKind::kSavgol;
  sg.past = 5;
  sg.degree = 3;
  tuned.Set(FilterKind::kSavgol, 4, sg);
  FilterParams bw;
  bw.kind = FilterKind::kButterworth;
  bw.cutoff_hz = 5.0;
  tuned.Set(FilterKind::kButterworth, 4, bw);

  EXPECT_EQ(tuned.GetAt(FilterKind::kGaussian, 4, 30).sigma_frames, 1.0);  // its own rate
  EXPECT_EQ(tuned.GetAt(FilterKind::kGaussian, 16, 120).sigma_frames, 4.0);
  EXPECT_EQ(tuned.GetAt(FilterKind::kGaussian, 32, 120).sigma_frames, 6.0);  // L = 8's entry
  EXPECT_EQ(tuned.GetAt(FilterKind::kGaussian, 16, 60).sigma_frames, 3.0);
  EXPECT_EQ(tuned.GetAt(FilterKind::kGaussian, 16, 120).past, 0);  // 0 is 3 sigma, still
  EXPECT_EQ(tuned.GetAt(FilterKind::kSavgol, 16, 120).past, 20);
  EXPECT_EQ(tuned.GetAt(FilterKind::kSavgol, 16, 120).degree, 3);
  EXPECT_EQ(tuned.GetAt(FilterKind::kButterworth, 16, 120).cutoff_hz, 5.0);  // Hz stay Hz
  EXPECT_EQ(tuned.TunedFrames(16, 120), 4);
  EXPECT_EQ(tuned.TunedFrames(5, 60), 3);  // rounded (2.5 away from zero)

  // The rate goes into the file; a file without it was tuned at 30 fps.
  tuned.fps = 60;
  const std::string path = ::testing::TempDir() + "/tuned60.json";
  tuned.Save(path);
  EXPECT_EQ(TunedFilters::Load(path).fps, 60.0);
  // 16 frames at 120 fps are 8 at 60: that entry, its sigma in frames of 120.
  EXPECT_EQ(TunedFilters::Load(path).GetAt(FilterKind::kGaussian, 16, 120).sigma_frames, 3.0);
  {
    std::ofstream out(path);
    out << R"({"filters": {"gaussian": {"4": {"sigma_frames": 1.0, "past": 0}}}})";
  }
  EXPECT_EQ(TunedFilters::Load(path).fps, 30.0);
  {
    std::ofstream out(path);
    out << R"({"fps": -5, "filters": {}})";
  }
  try {
    TunedFilters::Load(path);
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("fps"), std::string::npos) << e.what();
  }
}

TEST(TuneFilters, OnThePipelinesOutputScoresThatOutput) {
  // The "pipeline output": the walk with every angle 2 degrees off; the turn has none and is
  // left out. No filter can remove a constant offset: every tuned score is about 2 degrees.
  const std::string dir = ::testing::TempDir() + "/tune_pipeline";
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  Bvh measured = test::WalkClip();
  for (double& v : measured.motion.values) v += 2.0;
  WriteBvh(dir + "/walk.bvh", measured.skeleton, measured.motion);
  MotionSet set = Set();
  EXPECT_EQ(set.AttachPipelineOutputs(dir), 1);
  EXPECT_EQ(set.KeepPaired(), 1);
  ASSERT_EQ(set.clips().size(), 1u);
  EXPECT_EQ(set.clips()[0].name, "walk.bvh");
  const std::vector<CorruptedClip> clips = PipelineClips(set);
  ASSERT_EQ(clips.size(), 1u);
  const ChannelLayout& layout = set.layout();
  for (int a = 0; a < layout.num_angles(); ++a) {
    const int ch = layout.angle_channels[a];
    // Both sides went through BVH text (6 decimals): the offset survives to its rounding.
    EXPECT_NEAR(clips[0].channels[ch] - set.clips()[0].motion.values[ch], 2.0, 1e-5);
  }
  TuneConfig config;
  config.lookaheads = {0, 4};
  config.filters = {FilterKind::kGaussian};
  config.zero_phase = false;
  std::vector<TuneRow> rows;
  TuneFilters(set, clips, config, &rows);
  ASSERT_EQ(rows.size(), 2u);
  for (const TuneRow& r : rows) {
    EXPECT_NEAR(r.angle_rmse_deg, 2.0, 0.2);
    EXPECT_LT(r.mpjpe_mm, 0.0);  // not scored by position
  }
  // Scored by joint position error, as on the chain: every joint 2 degrees off moves them.
  config.by_mpjpe = true;
  rows.clear();
  TuneFilters(set, clips, config, &rows);
  ASSERT_EQ(rows.size(), 2u);
  for (const TuneRow& r : rows) EXPECT_GT(r.mpjpe_mm, 1.0);
}

}  // namespace
}  // namespace mocap
