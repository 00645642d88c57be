// A rig as the same cameras in a turned world: what a calibration of another up axis (z up,
// y down) gives for the same studio. Shared by the capture and the command-line tests.
#pragma once

#include <Eigen/Core>

#include "capture/calibration.h"
#include "capture/camera.h"

namespace mocap::test {

// Each camera turned with the world by `turn` (new from old), where it stands.
inline Rig TurnedWorld(Rig rig, const Eigen::Matrix3d& turn) {
  for (Camera& c : rig.cameras) {
    const Eigen::Vector3d centre = turn * c.Centre();
    SetRotation(c.Rotation() * turn.transpose(), &c);
    c.translation_m = -c.Rotation() * centre;
  }
  return rig;
}

}  // namespace mocap::test
