// mocap bench end to end: the figures it reports are there and make sense (their values are
// the machine's; nothing here asserts a speed).
#include <gtest/gtest.h>

#include <fstream>
#include <nlohmann/json.hpp>

#include "tests/service/cli/run_command.h"
#include "tests/service/test_util.h"

namespace mocap {
namespace {

nlohmann::json ReadJson(const std::string& path) {
  std::ifstream in(path);
  return nlohmann::json::parse(in);
}

void ExpectStage(const nlohmann::json& stages, const std::string& name) {
  ASSERT_TRUE(stages.contains(name)) << stages.dump();
  const double p50 = stages[name]["p50_us"], p99 = stages[name]["p99_us"];
  EXPECT_GE(p50, 0.0) << name;
  EXPECT_LE(p50, p99) << name;
  EXPECT_GT(stages[name]["samples"].get<int>(), 0) << name;
}

TEST(MocapBench, ThroughputReportsEveryStageOfTheDefaultPipeline) {
  const std::string dir = test::TempDir("bench_cli");
  const test::CommandResult run =
      test::RunCommand(std::string(MOCAP_EXECUTABLE) + " bench --detector white --cameras 4 --frames 40 --json " +
                       dir + "/bench.json");
  ASSERT_EQ(run.status, 0) << run.output;
  const nlohmann::json r = ReadJson(dir + "/bench.json");
  EXPECT_EQ(r["mode"], "throughput");
  EXPECT_EQ(r["filter"], "model");  // the embedded default's
  EXPECT_EQ(r["lookahead"], 4);
  EXPECT_EQ(r["cameras"], 4);
  EXPECT_EQ(r["frames"], 40);  // the lookahead's frames come out at the end too
  // fps is frames over the pipeline's busy time (rounded to 0.1).
  EXPECT_NEAR(r["fps"].get<double>(), 40 / r["pipeline_s"].get<double>(), 0.051);
  EXPECT_GT(r["rss_mb"].get<double>(), 0.0);  // 0: /proc/self/status was not read
  for (const char* stage :
       {"assembly_per_view", "triangulate", "ik", "filter", "encode", "frame_total"})
    ExpectStage(r["stages"], stage);
  // Every frame that came out went through the filter and the encoder once.
  EXPECT_EQ(r["stages"]["filter"]["samples"], 40);
  EXPECT_EQ(r["stages"]["encode"]["samples"], 40);
  EXPECT_NE(run.output.find("frames/s"), std::string::npos) << run.output;
}

TEST(MocapBench, LiveReportsLatencyAndDrops) {
  const std::string dir = test::TempDir("bench_live_cli");
  const test::CommandResult run = test::RunCommand(
      std::string(MOCAP_EXECUTABLE) + " bench --live --fps 120 --cameras 4 --frames 90 --json " +
      dir + "/live.json");
  ASSERT_EQ(run.status, 0) << run.output;
  // The embedded default's model reads 120 fps (4 frames a window sample of its 30 fps).
  const nlohmann::json r = ReadJson(dir + "/live.json");
  EXPECT_EQ(r["mode"], "live");
  EXPECT_EQ(r["filter"], "model");
  EXPECT_GT(r["rss_mb"].get<double>(), 0.0);  // 0: /proc/self/status was not read
  // The subscriber saw frames, and never more than the daemon sent.
  const int frames = r["frames"], received = r["received"], missed = r["subscriber_missed"];
  EXPECT_GT(received, 0);
  EXPECT_LE(received + missed, frames);
  EXPECT_LE(r["complete_sets"].get<int>(), received);
  // Latency: ordered percentiles; the lookahead wait is part of it, so the latency without it
  // is at most the latency, percentile for percentile.
  const double p50 = r["latency_p50_ms"], p99 = r["latency_p99_ms"], max = r["latency_max_ms"];
  EXPECT_GT(p50, 0.0);
  EXPECT_LE(p50, p99);
  EXPECT_LE(p99, max);
  EXPECT_LE(r["latency_no_lookahead_p50_ms"].get<double>(), p50);
  EXPECT_LE(r["latency_no_lookahead_p99_ms"].get<double>(), p99);
  ASSERT_GT(r["lookahead"].get<int>(), 0);
  ExpectStage(r["stages"], "lookahead_wait");
  EXPECT_GT(r["stages"]["lookahead_wait"]["p50_us"].get<double>(), 0.0);
  // Drops: camera views the input queue dropped plus frames the subscriber never saw.
  EXPECT_EQ(r["dropped"].get<int>(),
            r["input_queue_drops"].get<int>() + r["subscriber_missed"].get<int>());
  for (const char* stage : {"triangulate", "ik", "filter", "queue"})
    ExpectStage(r["stages"], stage);
}

// A config whose filter is the 30 fps model: a 120 fps or 50 fps live run times the model (its
// window samples 4 or 1 2/3 frames each); a 10 fps one, below half its rate, says it times One
// Euro instead.
TEST(MocapBench, LiveAtARateTheModelCannotRunTimesOneEuro) {
  const std::string dir = test::TempDir("bench_live_model");
  {
    std::ofstream config(dir + "/model.yaml");
    config << "filter:\n  kind: model\n";
  }
  for (const char* fps : {"120", "50", "10"}) {
    const test::CommandResult run = test::RunCommand(
        std::string(MOCAP_EXECUTABLE) + " bench --live --fps " + fps +
        " --cameras 4 --frames 30 --config " + dir + "/model.yaml --json " + dir + "/live.json");
    ASSERT_EQ(run.status, 0) << run.output;
    const bool model = std::string(fps) != "10";
    EXPECT_EQ(run.output.find(std::string("timing the one_euro filter at ") + fps + " fps") ==
                  std::string::npos,
              model)
        << run.output;
    EXPECT_EQ(ReadJson(dir + "/live.json")["filter"], model ? "model" : "one_euro") << fps;
  }
}

// Four cameras and many spikes (a limb taken from someone else in one or two views): with the
// IK dropping outliers no frame is lost, and the dropped keypoints are counted; without it
// (ik.outlier_m: 0) half the frames fail.
TEST(MocapBench, OnFourCamerasTheIkDropsOutliersInsteadOfFailingTheFrame) {
  const std::string dir = test::TempDir("bench_outliers");
  for (const bool drop : {true, false}) {
    {
      std::ofstream config(dir + "/spikes.yaml");
      config << "input:\n  synthetic:\n    spike_rate: 0.2\n";
      if (!drop) config << "ik:\n  outlier_m: 0\n";
    }
    const test::CommandResult run = test::RunCommand(
        std::string(MOCAP_EXECUTABLE) + " bench --cameras 4 --frames 300 --filter none --config " +
        dir + "/spikes.yaml --json " + dir + "/spikes.json");
    ASSERT_EQ(run.status, 0) << run.output;
    const nlohmann::json j = ReadJson(dir + "/spikes.json");
    if (drop) {
      EXPECT_EQ(j["ik_failures"], 0) << j.dump();
      EXPECT_GT(j["ik_outlier_keypoints"], 100) << j.dump();
    } else {
      EXPECT_GT(j["ik_failures"], 60) << j.dump();
      EXPECT_EQ(j["ik_outlier_keypoints"], 0) << j.dump();
    }
  }
}

TEST(MocapBench, SeveralSubjectsTimeTheAssociationAndEverySubjectsIk) {
  const std::string dir = test::TempDir("bench_subjects");
  const test::CommandResult run = test::RunCommand(
      std::string(MOCAP_EXECUTABLE) + " bench --subjects 3 --threads 2 --frames 60 --filter none --json " +
      dir + "/people.json");
  ASSERT_EQ(run.status, 0) << run.output;
  const nlohmann::json j = ReadJson(dir + "/people.json");
  EXPECT_EQ(j["subjects"], 3);
  EXPECT_EQ(j["frames"], 60);
  EXPECT_TRUE(j["stages"].contains("associate")) << j.dump();
  EXPECT_TRUE(j["stages"].contains("ik")) << j.dump();
  EXPECT_EQ(j["ik_failures"], 0) << j.dump();
  const test::CommandResult bad =
      test::RunCommand(std::string(MOCAP_EXECUTABLE) + " bench --subjects 0 --frames 5");
  EXPECT_NE(bad.status, 0);
  EXPECT_NE(bad.output.find("--subjects"), std::string::npos) << bad.output;
}

}  // namespace
}  // namespace mocap
