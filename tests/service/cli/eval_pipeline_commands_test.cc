// mocap eval-pipeline end to end: a folder of clips in, a table and JSON out.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "tests/service/cli/run_command.h"
#include "tests/service/test_util.h"

namespace mocap {
namespace {

TEST(MocapEvalPipeline, WritesTheTableAndJsonForAFolder) {
  const std::string dir = test::TempDir("eval_pipeline_cli");
  std::filesystem::create_directories(dir + "/clips");
  for (const char* clip : {"bow_active_30f.bvh", "walk_turn_left_90f.bvh"})
    std::filesystem::copy_file(test::DataPath(std::string("bvh/") + clip), dir + "/clips/" + clip);
  const test::CommandResult run = test::RunCommand(
      std::string(MOCAP_EXECUTABLE) + " eval-pipeline --data " + dir +
      "/clips --split all --cameras 6 --noise-px 2 --spikes on --seed 3 --lookahead 0,4 "
      "--methods none,gaussian --json " +
      dir + "/out.json");
  ASSERT_EQ(run.status, 0) << run.output;
  EXPECT_NE(run.output.find("2 files, 120 frames"), std::string::npos) << run.output;
  EXPECT_NE(run.output.find("eval-pipeline: 2/2 files"), std::string::npos) << run.output;
  std::ifstream in(dir + "/out.json");
  const nlohmann::json j = nlohmann::json::parse(in);
  EXPECT_EQ(j["data"]["files"], 2);
  EXPECT_EQ(j["noise"]["cameras"], 6);
  EXPECT_EQ(j["noise"]["seed"], 3);
  ASSERT_EQ(j["results"].size(), 3u);
  EXPECT_EQ(j["results"][2]["method"], "gaussian");
  EXPECT_EQ(j["results"][2]["lookahead"], 4);
  EXPECT_GT(j["results"][0]["mpjpe_mm"].get<double>(), 0.0);
}

TEST(MocapEvalPipeline, SaysWhenTheSplitHasNoFiles) {
  const std::string dir = test::TempDir("eval_pipeline_empty");
  std::filesystem::create_directories(dir + "/none");
  const test::CommandResult run =
      test::RunCommand(std::string(MOCAP_EXECUTABLE) + " eval-pipeline --data " + dir + "/none");
  EXPECT_EQ(run.status, 1);
  EXPECT_NE(run.output.find("no .bvh files in the dev split"), std::string::npos) << run.output;
}

}  // namespace
}  // namespace mocap
