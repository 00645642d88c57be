#include "capture/camera.h"

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>
#include <opencv2/calib3d.hpp>
#include <opencv2/core.hpp>
#include <vector>

#include "ik/input_error.h"

namespace mocap {
namespace {

cv::Matx33d CvIntrinsics(const Camera& c) {
  return cv::Matx33d(c.fx, 0.0, c.cx, 0.0, c.fy, c.cy, 0.0, 0.0, 1.0);
}

// Header over the camera's coefficients (no copy): 1 x 4 for fisheye, 1 x 5 otherwise.
cv::Mat CvDistortion(const Camera& c) {
  return cv::Mat(1, c.fisheye ? 4 : 5, CV_64F, const_cast<double*>(c.distortion.data()));
}

[[noreturn]] void Fail(const Camera& c, const std::string& source, int line,
                       const std::string& field, const std::string& problem) {
  throw InputError(source, line, "camera '" + c.name + "': " + field + ": " + problem);
}

void CheckFinite(const Camera& c, const std::string& source, int line, const std::string& field,
                 const double* values, int n) {
  for (int i = 0; i < n; ++i) {
    if (!std::isfinite(values[i])) {
      Fail(c, source, line, field, "value " + std::to_string(i + 1) + " is not finite");
    }
  }
}

}  // namespace

Eigen::Matrix3d Camera::Rotation() const {
  const double angle = rotation_rodrigues.norm();
  if (angle < 1e-15) return Eigen::Matrix3d::Identity();
  return Eigen::AngleAxisd(angle, rotation_rodrigues / angle).toRotationMatrix();
}

Eigen::Vector3d Camera::Centre() const { return -(Rotation().transpose() * translation_m); }

Eigen::Matrix3d Camera::Intrinsics() const {
  Eigen::Matrix3d K;
  K << fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0;
  return K;
}

void SetRotation(const Eigen::Matrix3d& cam_from_world_rotation, Camera* camera) {
  const Eigen::AngleAxisd aa(cam_from_world_rotation);
  camera->rotation_rodrigues = aa.angle() * aa.axis();
}

void ValidateCamera(const Camera& c, const std::string& source, int line) {
  if (c.width <= 0 || c.height <= 0) {
    Fail(c, source, line, "size",
         "image size " + std::to_string(c.width) + " x " + std::to_string(c.height) +
             " is not positive");
  }
  const double intrinsics[4] = {c.fx, c.fy, c.cx, c.cy};
  CheckFinite(c, source, line, "matrix", intrinsics, 4);
  if (c.fx <= 0.0 || c.fy <= 0.0) {
    Fail(c, source, line, "matrix",
         "focal length (" + std::to_string(c.fx) + ", " + std::to_string(c.fy) +
             ") is not positive");
  }
  const int expected_max = c.fisheye ? 4 : 5;
  if (c.num_distortion < 4 || c.num_distortion > expected_max) {
    Fail(c, source, line, "distortions",
         "expected " +
             std::string(c.fisheye ? "4 (fisheye k1..k4)" : "4 or 5 (k1, k2, p1, p2[, k3])") +
             " coefficients, got " + std::to_string(c.num_distortion));
  }
  CheckFinite(c, source, line, "distortions", c.distortion.data(), c.num_distortion);
  CheckFinite(c, source, line, "rotation", c.rotation_rodrigues.data(), 3);
  CheckFinite(c, source, line, "translation", c.translation_m.data(), 3);
}

void ProjectPoints(const Camera& camera, Span<const Eigen::Vector3d> points_in_world,
                   Span<Eigen::Vector2d> pixels) {
  MOCAP_CHECK(points_in_world.size() == pixels.size());
  if (points_in_world.empty()) return;
  const int n = static_cast<int>(points_in_world.size());
  const cv::Mat object(n, 1, CV_64FC3, const_cast<Eigen::Vector3d*>(points_in_world.data()));
  cv::Mat image(n, 1, CV_64FC2, pixels.data());
  const cv::Vec3d rvec(camera.rotation_rodrigues.x(), camera.rotation_rodrigues.y(),
                       camera.rotation_rodrigues.z());
  const cv::Vec3d tvec(camera.translation_m.x(), camera.translation_m.y(),
                       camera.translation_m.z());
  if (camera.fisheye) {
    cv::fisheye::projectPoints(object, image, rvec, tvec, CvIntrinsics(camera),
                               CvDistortion(camera));
  } else {
    cv::projectPoints(object, rvec, tvec, CvIntrinsics(camera), CvDistortion(camera), image);
  }
  MOCAP_CHECK(image.data == reinterpret_cast<uchar*>(pixels.data()));
  // OpenCV projects points behind the camera too (mirrored): mark them.
  const Eigen::Matrix3d R = camera.Rotation();
  const Eigen::Vector3d r3 = R.row(2).transpose();
  for (int i = 0; i < n; ++i) {
    const double z = r3.dot(points_in_world[i]) + camera.translation_m.z();
    if (!(z > 0.0)) pixels[i].setConstant(std::numeric_limits<double>::quiet_NaN());
  }
}

Eigen::Vector2d ProjectPoint(const Camera& camera, const Eigen::Vector3d& point_in_world) {
  Eigen::Vector2d pixel;
  ProjectPoints(camera, Span<const Eigen::Vector3d>(&point_in_world, 1),
                Span<Eigen::Vector2d>(&pixel, 1));
  return pixel;
}

void UndistortPoints(const Camera& camera, Span<const Eigen::Vector2d> pixels,
                     Span<Eigen::Vector2d> normalized, int iterations) {
  MOCAP_CHECK(pixels.size() == normalized.size());
  MOCAP_CHECK(pixels.data() != normalized.data() || pixels.empty());
  if (pixels.empty()) return;
  const int n = static_cast<int>(pixels.size());
  const cv::Mat src(n, 1, CV_64FC2, const_cast<Eigen::Vector2d*>(pixels.data()));
  cv::Mat dst(n, 1, CV_64FC2, normalized.data());
  MOCAP_CHECK(iterations >= 1);
  const cv::TermCriteria criteria(cv::TermCriteria::COUNT, iterations, 0.0);
  if (camera.fisheye) {
    cv::fisheye::undistortPoints(
        src, dst, CvIntrinsics(camera), CvDistortion(camera), cv::noArray(), cv::noArray(),
        cv::TermCriteria(cv::TermCriteria::COUNT + cv::TermCriteria::EPS, iterations, 1e-12));
  } else {
    cv::undistortPoints(src, dst, CvIntrinsics(camera), CvDistortion(camera), cv::noArray(),
                        cv::noArray(), criteria);
  }
  // The output header pointed at the caller's buffer; OpenCV must not have reallocated it.
  MOCAP_CHECK(dst.data == reinterpret_cast<uchar*>(normalized.data()));
}

}  // namespace mocap

namespace mocap {

int UndistortIterationsFor(const Camera& camera, double tolerance_px) {
  std::vector<Eigen::Vector2d> pixels;
  for (int iy = 0; iy <= 8; ++iy) {
    for (int ix = 0; ix <= 12; ++ix) {
      pixels.emplace_back((camera.width - 1) * ix / 12.0, (camera.height - 1) * iy / 8.0);
    }
  }
  Camera at_origin = camera;
  at_origin.rotation_rodrigues.setZero();
  at_origin.translation_m.setZero();
  std::vector<Eigen::Vector2d> normalized(pixels.size()), back(pixels.size());
  std::vector<Eigen::Vector3d> rays(pixels.size());
  for (int n = 1; n < kUndistortIterations; ++n) {
    UndistortPoints(camera, pixels, normalized, n);
    for (size_t i = 0; i < pixels.size(); ++i)
      rays[i] = Eigen::Vector3d(normalized[i].x(), normalized[i].y(), 1.0);
    ProjectPoints(at_origin, rays, back);
    double worst = 0.0;
    for (size_t i = 0; i < pixels.size(); ++i)
      worst = std::max(worst, (back[i] - pixels[i]).norm());
    if (worst <= tolerance_px) return n;
  }
  return kUndistortIterations;
}

}  // namespace mocap
