// `mocap synth --subjects N`: several performers in every output.
#include <gtest/gtest.h>
#include <Eigen/Geometry>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <map>
#include <sstream>

#include "capture/calibration.h"
#include "capture/keypoint_frame.h"
#include "capture/openpose_json.h"
#include "capture/session.h"
#include "ik/keypoint_layout.h"
#include "session.pb.h"
#include "tests/capture/turned_world.h"
#include "tests/service/cli/run_command.h"

namespace mocap {
namespace {

namespace fs = std::filesystem;

std::string Synth(const std::string& dir, const std::string& options) {
  fs::remove_all(dir);
  const test::CommandResult r =
      test::RunCommand(std::string(MOCAP_EXECUTABLE) + " synth --frames 12 --seed 4 --json-out " +
                       dir + "/json --session-out " + dir + "/s.mocap " + options);
  EXPECT_EQ(r.status, 0) << r.output;
  return r.output;
}

// (frame, camera) -> performers listed in detection_truth.csv, in person order.
std::map<std::pair<int64_t, std::string>, std::vector<int>> DetectionTruth(
    const std::string& path) {
  std::map<std::pair<int64_t, std::string>, std::vector<int>> out;
  std::ifstream in(path);
  std::string line;
  EXPECT_TRUE(std::getline(in, line)) << path;
  EXPECT_EQ(line, "frame,camera,person_index,performer");
  while (std::getline(in, line)) {
    std::stringstream s(line);
    std::string frame, camera, index, performer;
    std::getline(s, frame, ',');
    std::getline(s, camera, ',');
    std::getline(s, index, ',');
    std::getline(s, performer, ',');
    std::vector<int>& who = out[{std::stoll(frame), camera}];
    EXPECT_EQ(std::stoi(index), static_cast<int>(who.size()));
    who.push_back(std::stoi(performer));
  }
  return out;
}

TEST(MocapSynth, SeveralSubjectsArePeopleInEveryOutput) {
  const std::string dir = ::testing::TempDir() + "/synth_subjects";
  const std::string printed = Synth(dir, "--subjects 3 --clean");
  EXPECT_NE(printed.find("3 subjects per frame"), std::string::npos) << printed;
  const Rig rig = ReadCalibration(dir + "/json/calibration/Calib.toml");
  ASSERT_EQ(rig.size(), 8);
  const auto truth = DetectionTruth(dir + "/json/detection_truth.csv");
  // OpenPose JSON: three people per view, as the truth says, each a different performer.
  for (int64_t frame = 0; frame < 12; ++frame) {
    for (const Camera& c : rig.cameras) {
      CameraFrame2D view;
      ReadOpenPoseJson(
          (fs::path(dir) / "json" / "pose" / (c.name + "_json") / OpenPoseFileName(c.name, frame))
              .string(),
          Halpe26(), &view);
      EXPECT_EQ(view.num_people, 3) << c.name << " frame " << frame;
      std::vector<int> who = truth.at({frame, c.name});
      std::sort(who.begin(), who.end());
      EXPECT_EQ(who, (std::vector<int>{0, 1, 2}));
    }
  }
  // Every performer's ground truth.
  for (const char* file :
       {"ground_truth.bvh", "ground_truth_performer_1.bvh", "ground_truth_performer_2.bvh",
        "ground_truth_performer_2_keypoints.csv"})
    EXPECT_TRUE(fs::exists(fs::path(dir) / "json" / file)) << file;
  // The session's inputs carry them too.
  SessionReader reader(dir + "/s.mocap");
  pb::SessionRecord record;
  int inputs = 0;
  while (reader.Next(&record)) {
    if (!record.has_input()) continue;
    ++inputs;
    EXPECT_EQ(record.input().keypoints().people_size(), 3);
  }
  EXPECT_EQ(inputs, 12 * 8);
}

TEST(MocapSynth, GhostsAreExtraPeopleOfNobody) {
  const std::string dir = ::testing::TempDir() + "/synth_ghosts";
  Synth(dir, "--subjects 3 --clean --ghost-rate 0.3");
  const auto truth = DetectionTruth(dir + "/json/detection_truth.csv");
  ASSERT_EQ(truth.size(), 12u * 8);
  int ghosts = 0;
  for (const auto& [key, who] : truth) {
    const int nobody = static_cast<int>(std::count(who.begin(), who.end(), -1));
    EXPECT_LE(nobody, 1);
    EXPECT_EQ(static_cast<int>(who.size()) - nobody, 3);
    ghosts += nobody;
  }
  // 96 views at 0.3: 29 expected, binomial sigma 4.5.
  EXPECT_GT(ghosts, 12);
  EXPECT_LT(ghosts, 48);
}

TEST(MocapSynth, PerformersCycleThroughTheClipsGiven) {
  const std::string dir = ::testing::TempDir() + "/synth_clips";
  const std::string bvh = std::string(MOCAP_SOURCE_DIR) + "/tests/data/bvh/";
  Synth(dir, "--subjects 3 --clean --bvh " + bvh + "walk_turn_left_90f.bvh," + bvh +
                 "bow_active_30f.bvh");
  SessionReader reader(dir + "/s.mocap");
  EXPECT_EQ(reader.header().source,
            "mocap synth --seed 4 walk_turn_left_90f.bvh bow_active_30f.bvh --subjects 3");
  // Performers 0 and 2 walk (the same clip from other start frames), performer 1 bows.
  auto first_row = [&](const std::string& file) {
    std::ifstream in(fs::path(dir) / "json" / file);
    std::string header, row;
    std::getline(in, header);
    std::getline(in, row);
    return row;
  };
  const std::string walk0 = first_row("ground_truth_keypoints.csv");
  const std::string bow = first_row("ground_truth_performer_1_keypoints.csv");
  const std::string walk2 = first_row("ground_truth_performer_2_keypoints.csv");
  EXPECT_NE(walk0, bow);
  EXPECT_NE(walk0, walk2);
}

TEST(MocapSynth, OneSubjectWritesNoDetectionTruth) {
  const std::string dir = ::testing::TempDir() + "/synth_one";
  const std::string printed = Synth(dir, "--clean");
  EXPECT_EQ(printed.find("subjects per frame"), std::string::npos) << printed;
  EXPECT_FALSE(fs::exists(dir + "/json/detection_truth.csv"));
  EXPECT_FALSE(fs::exists(dir + "/json/ground_truth_performer_1.bvh"));
}

// Filmed with a calibration's cameras: a z-up world is turned y up, and films what its y-up
// twin films (the same views, the rig written y up); a ring's count beside it is refused.
TEST(MocapSynth, FilmsWithTheCamerasOfACalibrationOfAnyUp) {
  const std::string dir = ::testing::TempDir() + "/synth_calibration";
  fs::remove_all(dir);
  fs::create_directories(dir);
  test::CommandResult r = test::RunCommand(
      std::string(MOCAP_EXECUTABLE) + " synth --cameras 4 --frames 1 --rig-out " + dir + "/y.toml");
  ASSERT_EQ(r.status, 0) << r.output;
  WriteCalibration(
      dir + "/z.toml",
      test::TurnedWorld(
          ReadCalibration(dir + "/y.toml"),
          Eigen::AngleAxisd(std::acos(0.0), Eigen::Vector3d::UnitX()).toRotationMatrix()));
  const std::string y_printed =
      Synth(dir + "/from_y", "--subjects 2 --clean --calibration " + dir + "/y.toml");
  EXPECT_EQ(y_printed.find("up;"), std::string::npos) << y_printed;
  const std::string z_printed =
      Synth(dir + "/from_z", "--subjects 2 --clean --calibration " + dir + "/z.toml");
  EXPECT_NE(z_printed.find("its world is +z up"), std::string::npos) << z_printed;
  const Rig from_y = ReadCalibration(dir + "/from_y/json/calibration/Calib.toml");
  const Rig from_z = ReadCalibration(dir + "/from_z/json/calibration/Calib.toml");
  ASSERT_EQ(from_y.size(), 4);
  ASSERT_EQ(from_z.size(), 4);
  for (int c = 0; c < 4; ++c) {
    EXPECT_LT((from_z.cameras[c].Centre() - from_y.cameras[c].Centre()).norm(), 1e-6) << c;
    for (int64_t frame : {0, 11}) {
      const std::string file =
          from_y.cameras[c].name + "_json/" + OpenPoseFileName(from_y.cameras[c].name, frame);
      CameraFrame2D y_view, z_view;
      ReadOpenPoseJson(dir + "/from_y/json/pose/" + file, Halpe26(), &y_view);
      ReadOpenPoseJson(dir + "/from_z/json/pose/" + file, Halpe26(), &z_view);
      ASSERT_EQ(y_view.num_people, 2) << file;
      ASSERT_EQ(z_view.num_people, 2) << file;
      for (int p = 0; p < 2; ++p) {
        for (int k = 0; k < Halpe26().size(); ++k) {
          const Keypoint2D a = y_view.person(p)[k], b = z_view.person(p)[k];
          ASSERT_EQ(a.detected(), b.detected()) << file << " person " << p << " keypoint " << k;
          if (!a.detected()) continue;
          EXPECT_NEAR(a.x, b.x, 0.01) << file;
          EXPECT_NEAR(a.y, b.y, 0.01) << file;
        }
      }
    }
  }
  r = test::RunCommand(std::string(MOCAP_EXECUTABLE) +
                       " synth --frames 2 --cameras 4 --calibration " + dir +
                       "/z.toml --rig-out /dev/null");
  EXPECT_NE(r.status, 0);
  EXPECT_NE(r.output.find("--cameras"), std::string::npos) << r.output;
}

// The first keypoint's position per frame, from a ground-truth keypoints CSV.
std::vector<Eigen::Vector3d> FirstKeypointPath(const std::string& path) {
  std::ifstream in(path);
  std::string line;
  EXPECT_TRUE(std::getline(in, line)) << path;
  std::vector<Eigen::Vector3d> out;
  while (std::getline(in, line)) {
    std::stringstream s(line);
    std::string field;
    std::vector<double> v;
    while (std::getline(s, field, ',') && v.size() < 5) v.push_back(std::stod(field));
    out.emplace_back(v[2], v[3], v[4]);  // frame, time_s, then x, y, z
  }
  return out;
}

// Several performers: one whose clip ends within the take is said to restart it, at the
// frame where its ground truth jumps back to the clip's start (the biggest step of its take).
TEST(MocapSynth, APerformerWhoseClipRestartsWithinTheTakeIsSaidToJump) {
  const std::string dir = ::testing::TempDir() + "/synth_restart";
  fs::remove_all(dir);
  const test::CommandResult r =
      test::RunCommand(std::string(MOCAP_EXECUTABLE) +
                       " synth --subjects 3 --clean --frames 120 --seed 4 --json-out " + dir);
  ASSERT_EQ(r.status, 0) << r.output;
  std::stringstream lines(r.output);
  std::string line;
  int said = 0;
  while (std::getline(lines, line)) {
    int performer = -1;
    long long frame = -1;
    if (std::sscanf(line.c_str(), "synth: performer %d's clip restarts at frame %lld", &performer,
                    &frame) != 2)
      continue;
    ++said;
    const std::string csv =
        dir + "/" +
        (performer == 0 ? std::string("ground_truth_keypoints.csv")
                        : "ground_truth_performer_" + std::to_string(performer) + "_keypoints.csv");
    const std::vector<Eigen::Vector3d> path = FirstKeypointPath(csv);
    ASSERT_EQ(path.size(), 120u) << csv;
    ASSERT_GT(frame, 0);
    ASSERT_LT(frame, 120);
    std::vector<double> steps;
    size_t biggest = 1;
    for (size_t f = 1; f < path.size(); ++f) {
      steps.push_back((path[f] - path[f - 1]).norm());
      if (steps.back() > (path[biggest] - path[biggest - 1]).norm()) biggest = f;
    }
    EXPECT_EQ(static_cast<long long>(biggest), frame) << line;
    std::nth_element(steps.begin(), steps.begin() + steps.size() / 2, steps.end());
    EXPECT_GT((path[frame] - path[frame - 1]).norm(), 3 * steps[steps.size() / 2]) << line;
  }
  EXPECT_GE(said, 1) << r.output;
  // A take that ends before any clip does says nothing of it.
  EXPECT_EQ(Synth(dir, "--subjects 3 --clean").find("restarts"), std::string::npos);
}

TEST(MocapSynth, ASubjectCountOutOfRangeIsRefusedByName) {
  const test::CommandResult r = test::RunCommand(
      std::string(MOCAP_EXECUTABLE) + " synth --frames 2 --subjects 0 --rig-out /dev/null");
  EXPECT_NE(r.status, 0);
  EXPECT_NE(r.output.find("--subjects"), std::string::npos) << r.output;
}

}  // namespace
}  // namespace mocap
