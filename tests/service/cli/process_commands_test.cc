// mocap process end to end: a synthetic take of a performer taller than the bundled skeleton,
// in a Z-up world, laid out as OpenPose folders; the fitted keypoints against the rig's
// ground truth and against triangulation + a Pose2Sim-style zero-phase Butterworth.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include "capture/calibration.h"
#include "denoise/filters.h"
#include "denoise/model.h"
#include "ik/bvh.h"
#include "ik/keypoint_layout.h"
#include "tests/service/cli/run_command.h"
#include "tests/service/test_util.h"

namespace mocap {
namespace {

constexpr double kTaller = 1.1;

// The bundled walk with every OFFSET scaled: a performer of other proportions.
std::string ScaledClip(const std::string& dir) {
  std::ifstream in(std::string(MOCAP_DATA_DIR) + "/clips/walk_normal.bvh");
  std::ostringstream out;
  std::string line;
  const std::regex offset(R"(^(\s*OFFSET)\s+(\S+)\s+(\S+)\s+(\S+)\s*$)");
  std::smatch m;
  while (std::getline(in, line)) {
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (std::regex_match(line, m, offset)) {
      out << m[1] << " " << kTaller * std::stod(m[2]) << " " << kTaller * std::stod(m[3]) << " "
          << kTaller * std::stod(m[4]) << "\n";
    } else {
      out << line << "\n";
    }
  }
  const std::string path = dir + "/taller.bvh";
  std::ofstream(path) << out.str();
  return path;
}

// Ground truth keypoints per frame from the rig's CSV (frame, time, then x, y, z per keypoint).
std::vector<std::vector<Eigen::Vector3d>> ReadTruth(const std::string& path) {
  std::ifstream in(path);
  std::string line;
  std::getline(in, line);  // header
  std::vector<std::vector<Eigen::Vector3d>> frames;
  while (std::getline(in, line)) {
    std::vector<double> v;
    std::stringstream s(line);
    std::string cell;
    while (std::getline(s, cell, ',')) v.push_back(cell == "nan" ? NAN : std::stod(cell));
    std::vector<Eigen::Vector3d> points;
    for (size_t i = 2; i + 2 < v.size(); i += 3) points.emplace_back(v[i], v[i + 1], v[i + 2]);
    frames.push_back(points);
  }
  return frames;
}

TEST(MocapProcess, FitsATallerPerformerInAZUpWorldBetterThanFilteredTriangulation) {
  const std::string dir = test::TempDir("process");
  const std::string mocap = MOCAP_EXECUTABLE;
  const int frames = 90;
  test::CommandResult run = test::RunCommand(
      mocap + " synth --bvh " + ScaledClip(dir) + " --frames " + std::to_string(frames) +
      " --detector white --noise-px 2 --seed 5 --json-out " + dir + "/take");
  ASSERT_EQ(run.status, 0) << run.output;

  // The same rig in a Z-up world: world_z = R * world_y.
  const Eigen::Matrix3d z_from_y =
      Eigen::AngleAxisd(M_PI / 2, Eigen::Vector3d::UnitX()).toRotationMatrix();
  Rig rig = ReadCalibration(dir + "/take/calibration/Calib.toml");
  for (Camera& camera : rig.cameras) {
    const Eigen::Matrix3d rotation = camera.Rotation() * z_from_y.transpose();
    const Eigen::AngleAxisd aa(rotation);
    camera.rotation_rodrigues = aa.angle() * aa.axis();
  }
  WriteCalibration(dir + "/zup.toml", rig);

  run = test::RunCommand(mocap + " process --calib " + dir + "/zup.toml --openpose " + dir +
                         "/take/pose --out-bvh " + dir + "/out.bvh --out-points " + dir +
                         "/out.json");
  ASSERT_EQ(run.status, 0) << run.output;
  EXPECT_NE(run.output.find("world up z"), std::string::npos) << run.output;
  // The default filter is what measures best on the chain: the model, smoothed over the take.
  EXPECT_NE(run.output.find("filter model, lookahead 8, then zero-phase over the take"),
            std::string::npos)
      << run.output;
  std::smatch m;
  ASSERT_TRUE(std::regex_search(run.output, m, std::regex(R"(bone scales ([0-9.]+)\.\.([0-9.]+))")))
      << run.output;
  EXPECT_GT(std::stod(m[2]), 1.05) << "the performer's longer bones were fitted: " << run.output;

  const Bvh bvh = ReadBvh(dir + "/out.bvh");
  EXPECT_EQ(bvh.motion.num_frames, frames);
  nlohmann::json doc;
  std::ifstream(dir + "/out.json") >> doc;
  EXPECT_EQ(doc["layout"], "HALPE_26");
  EXPECT_EQ(doc["fps"], 30.0);
  ASSERT_EQ(doc["frames"].size(), static_cast<size_t>(frames));

  const std::vector<std::vector<Eigen::Vector3d>> truth = ReadTruth(dir + "/take/ground_truth_keypoints.csv");
  ASSERT_EQ(truth.size(), static_cast<size_t>(frames));
  const size_t num_keypoints = truth[0].size();
  auto point = [](const nlohmann::json& p) {
    return p.is_null() ? Eigen::Vector3d::Constant(NAN)
                       : Eigen::Vector3d(p[0].get<double>(), p[1].get<double>(), p[2].get<double>());
  };
  // Baseline: triangulated points, gaps filled linearly, 4th-order 6 Hz zero-phase
  // Butterworth per coordinate (Pose2Sim's defaults).
  std::vector<std::vector<double>> series(num_keypoints * 3, std::vector<double>(frames, NAN));
  for (int f = 0; f < frames; ++f)
    for (size_t k = 0; k < num_keypoints; ++k) {
      const Eigen::Vector3d p = point(doc["frames"][f]["triangulated_m"][k]);
      for (int a = 0; a < 3; ++a) series[3 * k + a][f] = p[a];
    }
  for (std::vector<double>& s : series) {
    int last = -1;
    for (int f = 0; f < frames; ++f) {
      if (std::isnan(s[f])) continue;
      if (last < 0)
        for (int g = 0; g < f; ++g) s[g] = s[f];
      else
        for (int g = last + 1; g < f; ++g) s[g] = s[last] + (s[f] - s[last]) * (g - last) / (f - last);
      last = f;
    }
    if (last < 0) continue;
    for (int g = last + 1; g < frames; ++g) s[g] = s[last];
    FiltFiltZeroPhase(4, 6.0, 30.0, s.data(), frames);
  }
  double fitted_sum = 0, baseline_sum = 0;
  int fitted_n = 0, baseline_n = 0, missing = 0;
  for (int f = 0; f < frames; ++f) {
    for (size_t k = 0; k < num_keypoints; ++k) {
      if (!truth[f][k].allFinite()) continue;
      const Eigen::Vector3d t = z_from_y * truth[f][k];
      const Eigen::Vector3d fitted = point(doc["frames"][f]["fitted_m"][k]);
      if (fitted.allFinite()) {
        fitted_sum += (fitted - t).norm();
        ++fitted_n;
      } else {
        ++missing;
      }
      const Eigen::Vector3d b(series[3 * k][f], series[3 * k + 1][f], series[3 * k + 2][f]);
      if (b.allFinite()) baseline_sum += (b - t).norm(), ++baseline_n;
    }
  }
  EXPECT_EQ(missing, 0) << "fitted keypoints are never missing while the performer is in view";
  ASSERT_GT(fitted_n, 0);
  ASSERT_GT(baseline_n, 0);
  const double fitted_mm = 1000 * fitted_sum / fitted_n, baseline_mm = 1000 * baseline_sum / baseline_n;
  std::printf("fitted %.1f mm, triangulated + Butterworth %.1f mm\n", fitted_mm, baseline_mm);
  RecordProperty("fitted_mm", std::to_string(fitted_mm));
  RecordProperty("baseline_mm", std::to_string(baseline_mm));
  EXPECT_LT(fitted_mm, baseline_mm) << "fitted " << fitted_mm << " mm, triangulated + Butterworth "
                                    << baseline_mm << " mm";
  EXPECT_LT(fitted_mm, 15.0);
}

// A performer walking into the volume: in the first 15 frames every camera sees only 2 to 9
// of the 12 limb keypoints (the right arm and leg first, then the left arm; never the torso
// as a whole) and nothing else. Rewrites the OpenPose files of those frames.
constexpr int kEnteringFrames = 15;
const char* const kEnteringOrder[] = {"right_wrist",   "right_elbow", "right_shoulder",
                                      "right_hip",     "right_knee",  "right_ankle",
                                      "left_shoulder", "left_elbow",  "left_wrist"};
int EnteringShown(int f) { return 2 + 7 * f / (kEnteringFrames - 1); }

void DropEnteringKeypoints(const std::string& pose_dir, const KeypointLayout& layout) {
  const std::regex frame_of(R"(_(\d+)_keypoints\.json$)");
  for (const auto& folder : std::filesystem::directory_iterator(pose_dir)) {
    std::vector<std::pair<long, std::string>> files;
    for (const auto& file : std::filesystem::directory_iterator(folder.path())) {
      std::smatch m;
      const std::string name = file.path().filename().string();
      if (std::regex_search(name, m, frame_of))
        files.emplace_back(std::stol(m[1]), file.path().string());
    }
    std::sort(files.begin(), files.end());
    for (int f = 0; f < kEnteringFrames && f < static_cast<int>(files.size()); ++f) {
      nlohmann::json doc;
      std::ifstream(files[f].second) >> doc;
      std::vector<bool> keep(layout.size(), false);
      for (int i = 0; i < EnteringShown(f); ++i) keep[layout.Find(kEnteringOrder[i])] = true;
      for (nlohmann::json& person : doc["people"]) {
        nlohmann::json& values = person["pose_keypoints_2d"];
        for (int k = 0; k < layout.size(); ++k)
          if (!keep[k])
            for (int c = 0; c < 3; ++c) values[3 * k + c] = 0.0;
      }
      std::ofstream(files[f].second) << doc.dump();
    }
  }
}

TEST(MocapProcess, PerformerEnteringTheVolumeIsFittedFromTheFirstDetection) {
  const std::string dir = test::TempDir("process_entering");
  const std::string mocap = MOCAP_EXECUTABLE;
  const int frames = 45;
  test::CommandResult run =
      test::RunCommand(mocap + " synth --bvh " + std::string(MOCAP_SOURCE_DIR) +
                       "/tests/data/bvh/walk_turn_left_90f.bvh --frames " + std::to_string(frames) +
                       " --noise-px 2 --seed 5 --no-distractor --json-out " + dir + "/take");
  ASSERT_EQ(run.status, 0) << run.output;
  const KeypointLayout& layout = Halpe26();
  DropEnteringKeypoints(dir + "/take/pose", layout);

  run = test::RunCommand(
      mocap + " process --calib " + dir + "/take/calibration/Calib.toml --openpose " + dir +
      "/take/pose --out-bvh " + dir + "/out.bvh --out-points " + dir +
      "/out.json --filter none");  // the fit itself, not smoothed with the frames after it
  ASSERT_EQ(run.status, 0) << run.output;
  EXPECT_NE(run.output.find("IK failed on 0 frames"), std::string::npos) << run.output;

  nlohmann::json doc;
  std::ifstream(dir + "/out.json") >> doc;
  ASSERT_EQ(doc["frames"].size(), static_cast<size_t>(frames));
  const std::vector<std::vector<Eigen::Vector3d>> truth =
      ReadTruth(dir + "/take/ground_truth_keypoints.csv");
  ASSERT_EQ(truth.size(), static_cast<size_t>(frames));
  auto point = [](const nlohmann::json& p) {
    return p.is_null()
               ? Eigen::Vector3d::Constant(NAN)
               : Eigen::Vector3d(p[0].get<double>(), p[1].get<double>(), p[2].get<double>());
  };
  auto joint = [&](const std::string& name) {
    for (size_t j = 0; j < doc["joints"].size(); ++j)
      if (doc["joints"][j] == name) return j;
    ADD_FAILURE() << "no joint " << name;
    return size_t{0};
  };
  const size_t hips = joint("Hips"), lower_arm_r = joint("LowerArm_R"),
               upper_leg_l = joint("UpperLeg_L"), lower_leg_l = joint("LowerLeg_L"),
               head = joint("Head");
  double fit_sum = 0, truth_sum = 0, all_sum = 0;
  int fit_n = 0, entering_triangulated = 0, partial = 0, all_n = 0;
  for (int f = 0; f < frames; ++f) {
    const nlohmann::json& frame = doc["frames"][f];
    const nlohmann::json& confidence = frame["joint_confidence"];
    for (int k = 0; k < layout.size(); ++k) {
      const Eigen::Vector3d fitted = point(frame["fitted_m"][k]);
      ASSERT_TRUE(fitted.allFinite()) << "frame " << f << " keypoint " << layout.keypoints[k];
      if (f < kEnteringFrames && truth[f][k].allFinite())
        all_sum += 1000 * (fitted - truth[f][k]).norm(), ++all_n;
      const Eigen::Vector3d triangulated = point(frame["triangulated_m"][k]);
      if (f >= kEnteringFrames || !triangulated.allFinite()) continue;
      ++entering_triangulated;
      // The fitted keypoints are those that were triangulated.
      const double d_mm = 1000 * (fitted - triangulated).norm();
      EXPECT_LT(d_mm, 30.0) << "frame " << f << " keypoint " << layout.keypoints[k];
      fit_sum += d_mm;
      truth_sum += 1000 * (fitted - truth[f][k]).norm();
      ++fit_n;
    }
    if (f < kEnteringFrames) {
      // Partial fits, or full ones from the next frame's pose where there are keypoints enough.
      EXPECT_TRUE(frame["ik"] == "partial" || frame["ik"] == "ok") << f << " " << frame["ik"];
      partial += frame["ik"] == "partial";
      EXPECT_EQ(confidence[lower_arm_r], 1.0) << f;
      for (size_t j : {hips, upper_leg_l, lower_leg_l, head})
        EXPECT_LE(confidence[j].get<double>(), 0.1) << f << " " << doc["joints"][j];
    } else {
      EXPECT_EQ(frame["ik"], "ok") << f;
      for (size_t j : {hips, lower_arm_r, upper_leg_l, lower_leg_l, head})
        EXPECT_EQ(confidence[j], 1.0) << f << " " << doc["joints"][j];
    }
  }
  EXPECT_GT(partial, 0);
  int shown = 0;
  for (int f = 0; f < kEnteringFrames; ++f) shown += EnteringShown(f);
  EXPECT_GE(entering_triangulated, shown - 5) << "what the cameras saw was triangulated";
  ASSERT_GT(fit_n, 0);
  std::printf(
      "entering, %d triangulated keypoints: fitted %.1f mm from the triangulated, %.1f mm from the "
      "truth; all %d keypoints of those frames %.1f mm from the truth\n",
      fit_n, fit_sum / fit_n, truth_sum / fit_n, all_n, all_sum / all_n);
  RecordProperty("entering_all_truth_mm", std::to_string(all_sum / all_n));
  // The joints no keypoint constrains are the next frames' (solved backward): measured 63 mm
  // over every keypoint, against 146 mm for a forward pass alone from the rest pose.
  EXPECT_LT(all_sum / all_n, 100.0);
  RecordProperty("entering_fit_mm", std::to_string(fit_sum / fit_n));
  RecordProperty("entering_truth_mm", std::to_string(truth_sum / fit_n));
}

// --filter model reads a take with windows of the time the model was trained on: a 60 fps model
// runs a 60 fps take one frame per window sample, a 30 fps model two, the 60 fps model a 90 fps
// take 1.5; a rate below half the model's is refused, naming it, and so is a damaged file.
TEST(MocapProcess, ModelFilterReadsATakeWithWindowsOfTheModelsTime) {
  const std::string dir = test::TempDir("process_model_fps");
  const std::string mocap = MOCAP_EXECUTABLE;
  test::CommandResult run =
      test::RunCommand(mocap + " synth --frames 40 --seed 2 --json-out " + dir + "/take");
  ASSERT_EQ(run.status, 0) << run.output;
  const std::string bundled = std::string(MOCAP_SOURCE_DIR) + "/models/default.pt";
  ModelInfo info = DenoiserModel::Load(bundled).info();
  ASSERT_NEAR(info.fps, 30.0, 1e-3);
  info.fps = 60.0;
  DenoiserModel::Create(info, 1).Save(dir + "/m60.pt");

  auto process = [&](const std::string& model, const std::string& fps,
                     const std::string& more = "") {
    return test::RunCommand(mocap + " process --calib " + dir +
                            "/take/calibration/Calib.toml --openpose " + dir +
                            "/take/pose --out-bvh " + dir + "/out.bvh --out-points " + dir +
                            "/out.json --filter model --model " + model + " --fps " + fps + more);
  };
  // The lookahead is 0.27 s of the take unless given (16 frames at 60 fps), at most what the
  // model's window holds: 15 frames of a 60 fps model's 16.
  run = process(dir + "/m60.pt", "60");
  ASSERT_EQ(run.status, 0) << run.output;
  EXPECT_TRUE(std::regex_search(
      run.output, std::regex(R"(filter model, lookahead 15, then zero-phase over the )"
                             R"(take, noise gate 2.5..3.5 px \(the take reads [0-9.]+ px\);)")))
      << run.output;
  EXPECT_EQ(run.output.find("samples"), std::string::npos) << run.output;
  EXPECT_EQ(ReadBvh(dir + "/out.bvh").motion.num_frames, 40);

  run = process(bundled, "60");
  ASSERT_EQ(run.status, 0) << run.output;
  EXPECT_NE(run.output.find("(its window samples 2 frames each)"), std::string::npos)
      << run.output;
  EXPECT_NE(run.output.find("lookahead 16,"), std::string::npos) << run.output;
  EXPECT_EQ(ReadBvh(dir + "/out.bvh").motion.num_frames, 40);

  run = process(dir + "/m60.pt", "90");
  ASSERT_EQ(run.status, 0) << run.output;
  EXPECT_NE(run.output.find("(its window samples 1.5 frames each)"), std::string::npos)
      << run.output;
  EXPECT_NE(run.output.find("lookahead 23,"), std::string::npos) << run.output;  // 24 of 1.5
  EXPECT_EQ(ReadBvh(dir + "/out.bvh").motion.num_frames, 40);

  run = process(dir + "/m60.pt", "20");
  EXPECT_EQ(run.status, 1) << run.output;
  EXPECT_NE(run.output.find("--fps"), std::string::npos) << run.output;
  EXPECT_NE(run.output.find("runs at 30 fps and up, not 20 fps"), std::string::npos)
      << run.output;
  // A lookahead given is taken as it is, up to what the window holds.
  run = process(dir + "/m60.pt", "60", " --lookahead 5");
  ASSERT_EQ(run.status, 0) << run.output;
  EXPECT_NE(run.output.find("filter model, lookahead 5,"), std::string::npos) << run.output;
  run = process(dir + "/m60.pt", "60", " --lookahead 16");
  EXPECT_EQ(run.status, 1) << run.output;
  EXPECT_NE(run.output.find("--lookahead: 16 frames: the model's window (16 samples of 1 frames) "
                            "holds at most 15"),
            std::string::npos)
      << run.output;
  // A model file that does not load is refused by name before the take is solved.
  std::ofstream(dir + "/damaged.pt") << "not a model\n";
  run = process(dir + "/damaged.pt", "60");
  EXPECT_EQ(run.status, 1) << run.output;
  EXPECT_NE(run.output.find(dir + "/damaged.pt: not a torch archive"), std::string::npos)
      << run.output;
  EXPECT_EQ(run.output.find("ik ["), std::string::npos) << run.output;
}

// The model's correction is gated by the take's reprojection error, as in the daemon: a clean
// take (0.5 px of detector noise) comes out as the fit itself; with the gate off (0,0) the
// network moves it. A gate whose high end is not above its low end is refused.
TEST(MocapProcess, ModelFilterLeavesACleanTakeAsItsFitUnlessTheGateIsOff) {
  const std::string dir = test::TempDir("process_gate");
  const std::string mocap = MOCAP_EXECUTABLE;
  test::CommandResult run = test::RunCommand(mocap + " synth --frames 60 --seed 3 --detector white "
                                             "--noise-px 0.5 --json-out " + dir + "/take");
  ASSERT_EQ(run.status, 0) << run.output;
  auto process = [&](const std::string& name, const std::string& options) {
    return test::RunCommand(mocap + " process --calib " + dir +
                            "/take/calibration/Calib.toml --openpose " + dir + "/take/pose --out-bvh " +
                            dir + "/" + name + ".bvh --out-points " + dir + "/" + name + ".json " +
                            options);
  };
  run = process("fit", "--filter none");
  ASSERT_EQ(run.status, 0) << run.output;
  std::smatch m;
  ASSERT_TRUE(std::regex_search(run.output, m, std::regex(R"(reprojection error ([0-9.]+) px)")))
      << run.output;
  EXPECT_GT(std::stod(m[1]), 0.0) << run.output;
  EXPECT_LT(std::stod(m[1]), 2.5) << "the take is below the gate's low end: " << run.output;
  run = process("gated", "--filter model");
  ASSERT_EQ(run.status, 0) << run.output;
  run = process("ungated", "--filter model --noise-gate 0,0");
  ASSERT_EQ(run.status, 0) << run.output;
  EXPECT_EQ(run.output.find("noise gate"), std::string::npos) << run.output;

  const Motion fit = ReadBvh(dir + "/fit.bvh").motion;
  const Motion gated = ReadBvh(dir + "/gated.bvh").motion;
  const Motion ungated = ReadBvh(dir + "/ungated.bvh").motion;
  ASSERT_EQ(gated.values.size(), fit.values.size());
  ASSERT_EQ(ungated.values.size(), fit.values.size());
  double gated_max = 0, ungated_max = 0;
  for (size_t i = 0; i < fit.values.size(); ++i) {
    gated_max = std::max(gated_max, std::abs(gated.values[i] - fit.values[i]));
    ungated_max = std::max(ungated_max, std::abs(ungated.values[i] - fit.values[i]));
  }
  EXPECT_LT(gated_max, 1e-3);   // channels in degrees and centimetres, written to 6 digits
  EXPECT_GT(ungated_max, 0.5);  // the network's correction of a clean take

  for (const char* bad : {"5,2.5", "3"}) {
    run = process("bad", std::string("--filter model --noise-gate ") + bad);
    EXPECT_EQ(run.status, 1) << bad << ": " << run.output;
    EXPECT_NE(run.output.find("--noise-gate"), std::string::npos) << run.output;
  }
}

// Mean |second difference| of a motion's rotation channels.
double RotationJitter(const Bvh& bvh) {
  double sum = 0;
  int count = 0;
  for (int f = 2; f < bvh.motion.num_frames; ++f)
    for (int i : bvh.skeleton.RotationChannelIndices())
      sum += std::abs(bvh.motion.frame(f)[i] - 2 * bvh.motion.frame(f - 1)[i] +
                      bvh.motion.frame(f - 2)[i]),
          ++count;
  return sum / count;
}

// Offline the whole take is known: the zero-phase Butterworth smooths the fit both ways, with no
// lookahead to give (the summary says none). On this 4-camera take the model's gate reads the
// error scaled to 8 views.
TEST(MocapProcess, ZeroPhaseButterworthSmoothsTheWholeTake) {
  const std::string dir = test::TempDir("process_zero_phase");
  const std::string mocap = MOCAP_EXECUTABLE;
  test::CommandResult run = test::RunCommand(mocap + " synth --frames 60 --seed 4 --detector white "
                                             "--noise-px 3 --cameras 4 --json-out " + dir + "/take");
  ASSERT_EQ(run.status, 0) << run.output;
  auto process = [&](const std::string& name, const std::string& filter) {
    return test::RunCommand(mocap + " process --calib " + dir +
                            "/take/calibration/Calib.toml --openpose " + dir + "/take/pose --out-bvh " +
                            dir + "/" + name + ".bvh --out-points " + dir + "/" + name +
                            ".json --filter " + filter);
  };
  run = process("fit", "none");
  ASSERT_EQ(run.status, 0) << run.output;
  EXPECT_NE(run.output.find("filter none; fitted"), std::string::npos) << run.output;
  run = process("smooth", "butterworth_zero_phase");
  ASSERT_EQ(run.status, 0) << run.output;
  EXPECT_NE(run.output.find("filter butterworth_zero_phase; fitted"), std::string::npos)
      << run.output;
  const Bvh fit = ReadBvh(dir + "/fit.bvh"), smooth = ReadBvh(dir + "/smooth.bvh");
  ASSERT_EQ(smooth.motion.num_frames, fit.motion.num_frames);
  EXPECT_LT(RotationJitter(smooth), 0.5 * RotationJitter(fit));
  // The model's gate reads the take as 8 views would leave it: on 4 cameras 1.14 times the
  // mean reprojection error (more where a frame lost a camera).
  run = process("model", "model");
  ASSERT_EQ(run.output.find("samples"), std::string::npos) << run.output;
  std::smatch m;
  ASSERT_TRUE(std::regex_search(
      run.output, m,
      std::regex(R"(reprojection error ([0-9.]+) px .*the take reads ([0-9.]+) px)")))
      << run.output;
  EXPECT_GT(std::stod(m[2]), 1.13 * std::stod(m[1])) << run.output;
  EXPECT_LT(std::stod(m[2]), 1.20 * std::stod(m[1])) << run.output;
  run = process("bad", "butterworth_both_ways");
  EXPECT_EQ(run.status, 1) << run.output;
  EXPECT_NE(run.output.find("unknown filter 'butterworth_both_ways'"), std::string::npos)
      << run.output;
}

// What real footage is scored by, without ground truth: the fitted keypoints' reprojection
// against the detections and the limb keypoints' jitter, of the IK's fit and of the filtered
// output, in the summary and the keypoint file. With white noise of 3 px the fit's reprojection
// median is about a 2D Gaussian's median radius (1.18 sigma, sigma grown with depth); a filter
// moves the keypoints off the detections a little and cuts the jitter; none changes nothing.
TEST(MocapProcess, TheSummaryScoresTheFitAgainstTheDetections) {
  const std::string dir = test::TempDir("process_quality");
  const std::string mocap = MOCAP_EXECUTABLE;
  test::CommandResult run = test::RunCommand(mocap +
                                             " synth --frames 60 --seed 4 --detector white "
                                             "--noise-px 3 --cameras 4 --json-out " +
                                             dir + "/take");
  ASSERT_EQ(run.status, 0) << run.output;
  struct Scores {
    double reprojection, reprojection_fit, jitter, jitter_fit;
  };
  auto process = [&](const std::string& filter) {
    run = test::RunCommand(mocap + " process --calib " + dir + "/take/calibration/Calib.toml " +
                           "--openpose " + dir + "/take/pose --out-bvh " + dir + "/" + filter +
                           ".bvh --out-points " + dir + "/" + filter + ".json --filter " + filter);
    EXPECT_EQ(run.status, 0) << run.output;
    std::smatch m;
    Scores s{};
    EXPECT_TRUE(std::regex_search(
        run.output, m,
        std::regex(
            R"(reprojection median ([0-9.]+) px filtered, ([0-9.]+) px the IK's fit .* )"
            R"(jitter of the 12 limb keypoints ([0-9.]+) mm/frame\^2 filtered, ([0-9.]+) the fit)")))
        << run.output;
    if (m.size() == 5) s = {std::stod(m[1]), std::stod(m[2]), std::stod(m[3]), std::stod(m[4])};
    const nlohmann::json q =
        nlohmann::json::parse(std::ifstream(dir + "/" + filter + ".json"))["quality"];
    EXPECT_EQ(q.size(), 1u);
    if (q.size() == 1) {
      EXPECT_NEAR(q[0]["reprojection_median_px"]["filtered"].get<double>(), s.reprojection, 0.01);
      EXPECT_NEAR(q[0]["limb_jitter_mm"]["fit"].get<double>(), s.jitter_fit, 0.01);
    }
    return s;
  };
  const Scores none = process("none");
  EXPECT_DOUBLE_EQ(none.reprojection, none.reprojection_fit);
  EXPECT_DOUBLE_EQ(none.jitter, none.jitter_fit);
  EXPECT_GT(none.reprojection_fit, 1.18 * 3.0 * 0.8);
  EXPECT_LT(none.reprojection_fit, 1.18 * 3.0 * 1.6);
  const Scores smooth = process("butterworth_zero_phase");
  EXPECT_DOUBLE_EQ(smooth.reprojection_fit, none.reprojection_fit);  // the same fit
  EXPECT_GE(smooth.reprojection, none.reprojection_fit);
  EXPECT_LT(smooth.reprojection, 1.2 * none.reprojection_fit);
  EXPECT_LT(smooth.jitter, 0.5 * none.jitter_fit);
}

// The summed length of a skeleton's bones below the root (the root's offset is its place).
double BoneLength(const Skeleton& skeleton) {
  double sum = 0;
  for (int j = 1; j < skeleton.num_joints(); ++j) sum += skeleton.offset(j).norm();
  return sum;
}

TEST(MocapProcess, SeveralPerformersGetABvhEachWithTheirOwnBoneLengths) {
  // Two performers, the second a 0.9 body, and ghost detections; --max-people 3 allows one
  // more than there is.
  const std::string dir = test::TempDir("process_people");
  const std::string mocap = MOCAP_EXECUTABLE;
  test::CommandResult run = test::RunCommand(
      mocap + " synth --subjects 2 --body-scales 1,0.9 --ghost-rate 0.05 --frames 90 --seed 3 " +
      "--json-out " + dir + "/take");
  ASSERT_EQ(run.status, 0) << run.output;
  run = test::RunCommand(mocap + " process --calib " + dir + "/take/calibration/Calib.toml " +
                         "--openpose " + dir + "/take/pose --out-bvh " + dir + "/out.bvh " +
                         "--out-points " + dir + "/out.json --max-people 3");
  ASSERT_EQ(run.status, 0) << run.output;
  EXPECT_FALSE(std::filesystem::exists(dir + "/out.bvh"));
  EXPECT_FALSE(std::filesystem::exists(dir + "/out_subject_3.bvh")) << run.output;
  const Bvh one = ReadBvh(dir + "/out_subject_1.bvh");
  const Bvh two = ReadBvh(dir + "/out_subject_2.bvh");
  EXPECT_EQ(one.motion.num_frames, 90);
  EXPECT_EQ(two.motion.num_frames, 90);
  // One is the smaller body: its fitted bones are about 0.9 of the other's.
  const double ratio = std::min(BoneLength(one.skeleton), BoneLength(two.skeleton)) /
                       std::max(BoneLength(one.skeleton), BoneLength(two.skeleton));
  EXPECT_NEAR(ratio, 0.9, 0.04) << run.output;
  // The keypoints: every frame lists the subjects tracked in it, both once they are found.
  std::ifstream in(dir + "/out.json");
  const nlohmann::json doc = nlohmann::json::parse(in);
  ASSERT_EQ(doc["frames"].size(), 90u);
  int both = 0;
  for (const nlohmann::json& frame : doc["frames"]) {
    EXPECT_FALSE(frame.contains("triangulated_m"));  // not at the top level with several
    const nlohmann::json& subjects = frame["subjects"];
    ASSERT_LE(subjects.size(), 2u);
    both += subjects.size() == 2;
    for (const nlohmann::json& s : subjects) {
      EXPECT_TRUE(s["subject"] == "subject_1" || s["subject"] == "subject_2") << s["subject"];
      EXPECT_EQ(s["triangulated_m"].size(), 26u);
      EXPECT_EQ(s["fitted_m"].size(), 26u);
    }
  }
  EXPECT_GE(both, 80);
}

TEST(MocapProcess, FoldersThatMatchNoCameraNameTheFolder) {
  const std::string dir = test::TempDir("process_bad");
  test::CommandResult run = test::RunCommand(std::string(MOCAP_EXECUTABLE) +
                                             " synth --frames 3 --seed 1 --json-out " + dir);
  ASSERT_EQ(run.status, 0) << run.output;
  std::filesystem::rename(dir + "/pose/cam_03_json", dir + "/pose/side_json");
  std::filesystem::remove_all(dir + "/pose/cam_04_json");
  run = test::RunCommand(std::string(MOCAP_EXECUTABLE) + " process --calib " + dir +
                         "/calibration/Calib.toml --openpose " + dir + "/pose --out-bvh " + dir +
                         "/o.bvh --out-points " + dir + "/o.json");
  EXPECT_EQ(run.status, 1) << run.output;
  EXPECT_NE(run.output.find(dir + "/pose"), std::string::npos) << run.output;
  EXPECT_FALSE(std::filesystem::exists(dir + "/o.bvh"));
}

}  // namespace
}  // namespace mocap
