// A calibrated camera: pinhole intrinsics, OpenCV lens distortion and its pose in the world.
//
// cam_from_world: x_in_cam = R * x_in_world + t, with R = Rodrigues(rotation_rodrigues) and
// t = translation_m. The camera frame is OpenCV's: x right, y down, z forward (the optical
// axis). Pixel coordinates: (0, 0) is the centre of the top-left pixel. Lengths in metres.
// Projection and undistortion go through OpenCV (cv::projectPoints, cv::undistortPoints and
// their cv::fisheye counterparts).
#pragma once

#include <Eigen/Core>
#include <array>
#include <string>
#include <vector>

#include "ik/span.h"

namespace mocap {

struct Camera {
  std::string name;
  int width = 0;  // image size in pixels
  int height = 0;
  double fx = 0.0;  // focal lengths and principal point in pixels
  double fy = 0.0;
  double cx = 0.0;
  double cy = 0.0;
  // Pinhole: k1, k2, p1, p2, k3. Fisheye (OpenCV's equidistant model): k1, k2, k3, k4, unused.
  std::array<double, 5> distortion = {0.0, 0.0, 0.0, 0.0, 0.0};
  int num_distortion = 5;  // how many coefficients the file gave (4 or 5); kept for writing
  bool fisheye = false;
  Eigen::Vector3d rotation_rodrigues = Eigen::Vector3d::Zero();  // cam_from_world
  Eigen::Vector3d translation_m = Eigen::Vector3d::Zero();       // cam_from_world

  // R of cam_from_world.
  Eigen::Matrix3d Rotation() const;
  // The camera centre in the world (where x_in_cam = 0): -R^T t.
  Eigen::Vector3d Centre() const;
  // The 3x3 intrinsic matrix K.
  Eigen::Matrix3d Intrinsics() const;
  // Mean focal length in pixels: turns normalised-plane distances into pixels.
  double focal_px() const { return 0.5 * (fx + fy); }
  bool InImage(double x, double y, double margin_px = 0.0) const {
    return x >= -0.5 - margin_px && y >= -0.5 - margin_px && x <= width - 0.5 + margin_px &&
           y <= height - 0.5 + margin_px;
  }
};

// Sets the rotation from a cam_from_world matrix.
void SetRotation(const Eigen::Matrix3d& cam_from_world_rotation, Camera* camera);

// Throws InputError "source:line: camera 'NAME': FIELD: problem" when the camera is not
// usable: image size not positive, focal length not positive, any value not finite, a
// distortion count other than 4 or 5 (4 for fisheye).
void ValidateCamera(const Camera& camera, const std::string& source, int line = 0);

// World points to pixels, with distortion. A point at or behind the camera's plane (z <= 0
// in the camera frame) gets NaN. `pixels` must have the size of `points_in_world`.
void ProjectPoints(const Camera& camera, Span<const Eigen::Vector3d> points_in_world,
                   Span<Eigen::Vector2d> pixels);
Eigen::Vector2d ProjectPoint(const Camera& camera, const Eigen::Vector3d& point_in_world);

// Pixels to undistorted normalised image coordinates (x / z, y / z in the camera frame):
// one OpenCV call for all points, no allocation. `normalized` must have the size of `pixels`
// and may not alias it. OpenCV inverts the distortion by fixed-point iteration; the default
// count is enough for strong barrel lenses (1e-3 px at the corners of k1 = -0.28); the hot
// path uses UndistortIterationsFor() per camera instead.
inline constexpr int kUndistortIterations = 20;
void UndistortPoints(const Camera& camera, Span<const Eigen::Vector2d> pixels,
                     Span<Eigen::Vector2d> normalized, int iterations = kUndistortIterations);

// The fewest iterations (at most kUndistortIterations) after which undistorting any pixel of
// the image (a grid, corners included) and projecting it again lands within `tolerance_px`.
int UndistortIterationsFor(const Camera& camera, double tolerance_px);

}  // namespace mocap
