// Helpers shared by the capture tests: a temporary folder and a small synthetic rig.
#pragma once

#include <unistd.h>

#include <cstdio>
#include <filesystem>
#include <random>
#include <string>

#include "capture/calibration.h"
#include "capture/synthetic_rig.h"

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

}  // namespace mocap::test
