// mocap process end to end: a synthetic take of a performer taller than the bundled skeleton,
// in a Z-up world, laid out as OpenPose folders; the fitted keypoints against the rig's
// ground truth and against triangulation + a Pose2Sim-style zero-phase Butterworth.
#include <gtest/gtest.h>

#include <Eigen/Geometry>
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
#include "ik/bvh.h"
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
