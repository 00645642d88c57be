// mocap eval-pipeline end to end: a folder of clips in, a table and JSON out.
#include <gtest/gtest.h>
#include <Eigen/Geometry>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "capture/calibration.h"
#include "tests/capture/turned_world.h"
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

std::string ClipsDir(const std::string& name) {
  const std::string dir = test::TempDir(name);
  std::filesystem::create_directories(dir + "/clips");
  for (const char* clip : {"bow_active_30f.bvh", "walk_turn_left_90f.bvh"})
    std::filesystem::copy_file(test::DataPath(std::string("bvh/") + clip), dir + "/clips/" + clip);
  return dir;
}

TEST(MocapEvalPipeline, SweepsNoiseScalesOnTheRealisticDetectorAndReportsJitter) {
  const std::string dir = ClipsDir("eval_pipeline_sweep");
  const test::CommandResult run = test::RunCommand(
      std::string(MOCAP_EXECUTABLE) + " eval-pipeline --data " + dir +
      "/clips --split all --methods none --noise-scale 0.5,2 --json " + dir + "/out.json");
  ASSERT_EQ(run.status, 0) << run.output;
  EXPECT_NE(run.output.find("jitter_mm"), std::string::npos) << run.output;
  std::ifstream in(dir + "/out.json");
  const nlohmann::json j = nlohmann::json::parse(in);
  ASSERT_TRUE(j.is_array());
  ASSERT_EQ(j.size(), 2u);
  EXPECT_EQ(j[0]["noise"]["detector"], "realistic");  // the default
  EXPECT_EQ(j[0]["noise"]["noise_scale"], 0.5);
  EXPECT_EQ(j[1]["noise"]["noise_scale"], 2.0);
  const nlohmann::json& low = j[0]["results"][0];
  const nlohmann::json& high = j[1]["results"][0];
  // Four times the detector's error: more error, and more jitter in the output.
  EXPECT_GT(high["mpjpe_mm"].get<double>(), 1.5 * low["mpjpe_mm"].get<double>());
  EXPECT_GT(high["jitter_mm"].get<double>(), 1.5 * low["jitter_mm"].get<double>());
  // The output's jitter holds the motion's own second difference too: never zero.
  EXPECT_GT(low["jitter_mm"].get<double>(), 0.0);
}

// The offline methods, as mocap process filters a take: the zero-phase Butterworth once (L -1),
// the model at each lookahead; both smoother than the IK output. One performer only.
TEST(MocapEvalPipeline, ScoresTheOfflineFiltersOfMocapProcess) {
  const std::string dir = ClipsDir("eval_pipeline_offline");
  const test::CommandResult run = test::RunCommand(
      std::string(MOCAP_EXECUTABLE) + " eval-pipeline --data " + dir +
      "/clips --split all --cameras 4 --seed 2 --lookahead 4 "
      "--methods none,butterworth_zero_phase,model_offline --json " + dir + "/out.json");
  ASSERT_EQ(run.status, 0) << run.output;
  std::ifstream in(dir + "/out.json");
  const nlohmann::json j = nlohmann::json::parse(in);
  ASSERT_EQ(j["results"].size(), 3u);
  const nlohmann::json& none = j["results"][0];
  const nlohmann::json& zero_phase = j["results"][1];
  const nlohmann::json& model = j["results"][2];
  EXPECT_EQ(zero_phase["method"], "butterworth_zero_phase");
  EXPECT_EQ(zero_phase["lookahead"], -1);
  EXPECT_EQ(model["method"], "model_offline");
  EXPECT_EQ(model["lookahead"], 4);
  for (const nlohmann::json* r : {&zero_phase, &model}) {
    EXPECT_LT((*r)["jitter_mm"].get<double>(), 0.6 * none["jitter_mm"].get<double>()) << *r;
    EXPECT_EQ((*r)["tracked_pct"], none["tracked_pct"]) << *r;
  }

  const test::CommandResult people = test::RunCommand(
      std::string(MOCAP_EXECUTABLE) + " eval-pipeline --data " + dir +
      "/clips --split all --subjects 2 --methods none,model_offline");
  EXPECT_EQ(people.status, 1) << people.output;
  EXPECT_NE(people.output.find("--methods: model_offline is for one performer"), std::string::npos)
      << people.output;
}

TEST(MocapEvalPipeline, FilmsAtTheRateAsked) {
  const std::string dir = ClipsDir("eval_pipeline_fps");
  const test::CommandResult run = test::RunCommand(
      std::string(MOCAP_EXECUTABLE) + " eval-pipeline --data " + dir +
      "/clips --split all --methods none,gaussian --lookahead 4 --fps 60 --json " + dir +
      "/out.json");
  ASSERT_EQ(run.status, 0) << run.output;
  std::ifstream in(dir + "/out.json");
  const nlohmann::json j = nlohmann::json::parse(in);
  // 30 and 90 frames at 30 fps resampled to 60: 59 and 179 frames.
  EXPECT_EQ(j["data"]["frames"], 59 + 179);
  EXPECT_EQ(j["noise"]["fps"], 60.0);
  EXPECT_GT(j["results"][0]["tracked_pct"].get<double>(), 90.0);
}

TEST(MocapEvalPipeline, RefusesOutOfRangeNoiseParametersByName) {
  const std::string dir = ClipsDir("eval_pipeline_refuse");
  const std::string base =
      std::string(MOCAP_EXECUTABLE) + " eval-pipeline --data " + dir + "/clips --split all ";
  for (const auto& [flags, name] : {std::pair{"--noise-scale 0", "--noise-scale"},
                                    {"--noise-scale 1,-2", "--noise-scale"},
                                    {"--detector pink", "--detector"},
                                    {"--fps -30", "--fps"},
                                    {"--dropout 1.5", "dropout_prob"},
                                    {"--noise-gate 5,2.5", "--noise-gate"},
                                    {"--noise-gate 2.5,3.5,2", "--noise-gate"},
                                    {"--noise-gate 3", "--noise-gate"}}) {
    const test::CommandResult run = test::RunCommand(base + flags);
    EXPECT_EQ(run.status, 1) << flags;
    EXPECT_NE(run.output.find(name), std::string::npos) << flags << ": " << run.output;
  }
  // The help names the gate's values as they are given (not CLI11's count of them).
  const test::CommandResult help =
      test::RunCommand(std::string(MOCAP_EXECUTABLE) + " eval-pipeline --help");
  EXPECT_NE(help.output.find("--noise-gate LOW,HIGH[,CAUSAL_HIGH]=[2.5,3.5,5]\n"),
            std::string::npos)
      << help.output;
  const test::CommandResult synth = test::RunCommand(
      std::string(MOCAP_EXECUTABLE) + " synth --noise-scale 0 --rig-out " + dir + "/rig.toml");
  EXPECT_EQ(synth.status, 1);
  EXPECT_NE(synth.output.find("--noise-scale"), std::string::npos) << synth.output;
}

// Several performers, closer together than by default: the spacing reaches the rig (the JSON
// records it, and each group's figures; a crowd of two still has both followed); none at all
// is refused by name.
TEST(MocapEvalPipeline, PlacesSeveralPerformersAtTheSpacingAsked) {
  const std::string dir = ClipsDir("eval_pipeline_spacing");
  const std::string base = std::string(MOCAP_EXECUTABLE) + " eval-pipeline --data " + dir +
                           "/clips --split all --subjects 2 --methods none --lookahead 0 --seed 1";
  test::CommandResult run = test::RunCommand(base + " --spacing 0.9 --json " + dir + "/out.json");
  ASSERT_EQ(run.status, 0) << run.output;
  std::ifstream in(dir + "/out.json");
  const nlohmann::json j = nlohmann::json::parse(in);
  EXPECT_DOUBLE_EQ(j["people"]["spacing_m"].get<double>(), 0.9);
  EXPECT_EQ(j["data"]["subjects"], 2);
  EXPECT_LT(j["results"][0]["missed_pct"].get<double>(), 5.0);
  // Each group's own figures, named by its files (here the one group of both clips).
  ASSERT_EQ(j["groups"].size(), 1u);
  EXPECT_EQ(j["groups"][0]["files"],
            nlohmann::json::array({"bow_active_30f.bvh", "walk_turn_left_90f.bvh"}));
  EXPECT_EQ(j["groups"][0]["results"][0]["truth_subject_frames"],
            j["results"][0]["truth_subject_frames"]);
  run = test::RunCommand(base + " --spacing 0");
  EXPECT_EQ(run.status, 1) << run.output;
  EXPECT_NE(run.output.find("--spacing"), std::string::npos) << run.output;
}

TEST(MocapEvalPipeline, FilmsWithTheCamerasOfACalibration) {
  const std::string dir = ClipsDir("eval_pipeline_calibration");
  test::CommandResult run =
      test::RunCommand(std::string(MOCAP_EXECUTABLE) + " synth --cameras 5 --frames 1 --rig-out " +
                       dir + "/rig.toml");
  ASSERT_EQ(run.status, 0) << run.output;
  const std::string base = std::string(MOCAP_EXECUTABLE) + " eval-pipeline --data " + dir +
                           "/clips --split all --subjects 2 --methods none --lookahead 0 --seed 1" +
                           " --calibration " + dir + "/rig.toml";
  run = test::RunCommand(base + " --json " + dir + "/out.json");
  ASSERT_EQ(run.status, 0) << run.output;
  EXPECT_NE(run.output.find("5 cameras of " + dir + "/rig.toml"), std::string::npos) << run.output;
  std::ifstream in(dir + "/out.json");
  const nlohmann::json j = nlohmann::json::parse(in);
  EXPECT_EQ(j["noise"]["cameras"], 5);
  EXPECT_LT(j["results"][0]["missed_pct"].get<double>(), 5.0);
  // The calibration's cameras are the rig: a ring's count beside it is a contradiction.
  run = test::RunCommand(base + " --cameras 4");
  EXPECT_EQ(run.status, 1) << run.output;
  EXPECT_NE(run.output.find("--cameras"), std::string::npos) << run.output;

  // The same rig in a z-up world, as Pose2Sim and most floor calibrations give it: turned
  // back y up, it films the same takes (the same figures but for rounding).
  WriteCalibration(
      dir + "/rig_z.toml",
      test::TurnedWorld(
          ReadCalibration(dir + "/rig.toml"),
          Eigen::AngleAxisd(std::acos(0.0), Eigen::Vector3d::UnitX()).toRotationMatrix()));
  run = test::RunCommand(std::string(MOCAP_EXECUTABLE) + " eval-pipeline --data " + dir +
                         "/clips --split all --subjects 2 --methods none --lookahead 0 --seed 1" +
                         " --calibration " + dir + "/rig_z.toml --json " + dir + "/out_z.json");
  ASSERT_EQ(run.status, 0) << run.output;
  EXPECT_NE(run.output.find("its world is +z up"), std::string::npos) << run.output;
  std::ifstream in_z(dir + "/out_z.json");
  const nlohmann::json z = nlohmann::json::parse(in_z);
  EXPECT_NEAR(z["results"][0]["mpjpe_mm"].get<double>(),
              j["results"][0]["mpjpe_mm"].get<double>(),
              0.01 * j["results"][0]["mpjpe_mm"].get<double>());
  EXPECT_NEAR(z["results"][0]["missed_pct"].get<double>(),
              j["results"][0]["missed_pct"].get<double>(), 0.5);
}

}  // namespace
}  // namespace mocap
