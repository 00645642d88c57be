// Helpers shared by the capture tests: a temporary folder and a small synthetic rig.
#pragma once

#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <random>
#include <string>

#include "capture/calibration.h"
#include "capture/synthetic_rig.h"
#include "ik/keypoint_layout.h"

namespace mocap::test {

// A fresh folder under the system's temporary folder, removed with the object.
class TempDir {
 public:
  explicit TempDir(const std::string& name) {
    static int counter = 0;
    path_ = std::filesystem::temp_directory_path() /
            ("mocap_" + name + "_" + std::to_string(::getpid()) + "_" + std::to_string(counter++));
    std::filesystem::remove_all(path_);
    std::filesystem::create_directories(path_);
  }
  ~TempDir() { std::filesystem::remove_all(path_); }
  std::string Path(const std::string& relative) const { return (path_ / relative).string(); }
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
};

// An 8-camera ring of radius 4.5 m looking at (0, 1, 0), Y up, mild distortion.
inline Rig TestRing(int cameras = 8, double radius_m = 4.5) {
  RingRigConfig config;
  config.num_cameras = cameras;
  config.radius_m = radius_m;
  return MakeRingRig(config);
}

// A plausible standing pose: 26 HALPE keypoints around `centre` (metres, Y up).
inline std::vector<Eigen::Vector3d> Pose(const Eigen::Vector3d& centre) {
  std::vector<Eigen::Vector3d> points;
  for (int k = 0; k < Halpe26().size(); ++k) {
    const double height = 0.05 + 1.7 * (1.0 - k / 26.0);
    const double side = (k % 2 ? 1.0 : -1.0) * (0.1 + 0.02 * (k % 5));
    points.push_back(centre + Eigen::Vector3d(side, height, 0.05 * ((k * 7) % 3 - 1)));
  }
  return points;
}

// Exact projections of people (each a full pose) into every camera of the rig.
inline FrameSet Project(const Rig& rig, const std::vector<std::vector<Eigen::Vector3d>>& people) {
  FrameSet set;
  set.frame_number = 1;
  set.views.resize(rig.size());
  set.present.assign(rig.size(), 1);
  set.num_present = rig.size();
  const int K = Halpe26().size();
  std::vector<Eigen::Vector2d> px(K);
  for (int c = 0; c < rig.size(); ++c) {
    CameraFrame2D& v = set.views[c];
    v.camera = c;
    v.Resize(&Halpe26(), static_cast<int>(people.size()));
    for (size_t p = 0; p < people.size(); ++p) {
      ProjectPoints(rig.cameras[c], people[p], px);
      for (int k = 0; k < K; ++k)
        v.person(static_cast<int>(p))[k] =
            Keypoint2D{static_cast<float>(px[k].x()), static_cast<float>(px[k].y()), 1.0f};
      v.track_ids[p] = 0;
    }
  }
  return set;
}

}  // namespace mocap::test
