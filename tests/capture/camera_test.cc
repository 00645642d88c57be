#include "capture/camera.h"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "ik/input_error.h"
#include "tests/capture/test_util.h"

namespace mocap {
namespace {

Camera LookingDownZ(const std::array<double, 5>& distortion, bool fisheye = false) {
  Camera c;
  c.name = "test";
  c.width = 1920;
  c.height = 1080;
  c.fx = 1000.0;
  c.fy = 1010.0;
  c.cx = 955.5;
  c.cy = 541.0;
  c.distortion = distortion;
  c.num_distortion = fisheye ? 4 : 5;
  c.fisheye = fisheye;
  return c;
}

// OpenCV's pinhole distortion model written out independently of OpenCV.
Eigen::Vector2d DistortByHand(const Camera& c, const Eigen::Vector2d& n) {
  const double k1 = c.distortion[0], k2 = c.distortion[1], p1 = c.distortion[2],
               p2 = c.distortion[3], k3 = c.distortion[4];
  const double x = n.x(), y = n.y(), r2 = x * x + y * y;
  const double radial = 1 + k1 * r2 + k2 * r2 * r2 + k3 * r2 * r2 * r2;
  const double xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x);
  const double yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y;
  return Eigen::Vector2d(c.fx * xd + c.cx, c.fy * yd + c.cy);
}

TEST(Camera, ProjectionMatchesTheDistortionModel) {
  Camera c = LookingDownZ({-0.12, 0.03, 0.0007, -0.0004, -0.004});
  c.rotation_rodrigues = Eigen::Vector3d(0.1, -0.2, 0.05);
  c.translation_m = Eigen::Vector3d(0.3, -0.1, 4.0);
  const Eigen::Matrix3d R = c.Rotation();
  for (const Eigen::Vector3d& p : {Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(1.2, -0.7, 0.4),
                                   Eigen::Vector3d(-1.5, 0.9, -1.0)}) {
    const Eigen::Vector3d q = R * p + c.translation_m;
    const Eigen::Vector2d expected = DistortByHand(c, q.head<2>() / q.z());
    EXPECT_LT((ProjectPoint(c, p) - expected).norm(), 1e-9) << p.transpose();
  }
}

TEST(Camera, PointsBehindTheCameraProjectToNaN) {
  const Camera c = LookingDownZ({0, 0, 0, 0, 0});
  EXPECT_TRUE(ProjectPoint(c, Eigen::Vector3d(0.1, 0.2, -1.0)).array().isNaN().all());
  EXPECT_TRUE(ProjectPoint(c, Eigen::Vector3d(0.1, 0.2, 0.0)).array().isNaN().all());
  EXPECT_TRUE(ProjectPoint(c, Eigen::Vector3d(0.1, 0.2, 1.0)).allFinite());
}

// Pixels all over the image, corners included -> undistorted -> projected again.
void ExpectRoundTrip(const Camera& c, double tolerance_px) {
  std::vector<Eigen::Vector2d> pixels;
  for (double y = 0; y <= c.height - 1; y += (c.height - 1) / 8.0) {
    for (double x = 0; x <= c.width - 1; x += (c.width - 1) / 12.0) pixels.emplace_back(x, y);
  }
  std::vector<Eigen::Vector2d> normalized(pixels.size());
  UndistortPoints(c, pixels, normalized);
  std::vector<Eigen::Vector3d> rays;
  for (const Eigen::Vector2d& n : normalized) rays.emplace_back(n.x(), n.y(), 1.0);
  std::vector<Eigen::Vector2d> back(rays.size());
  ProjectPoints(c, rays, back);
  double worst = 0.0;
  for (size_t i = 0; i < pixels.size(); ++i) worst = std::max(worst, (back[i] - pixels[i]).norm());
  EXPECT_LT(worst, tolerance_px);
}

TEST(Camera, DistortionRoundTripMildLens) {
  ExpectRoundTrip(LookingDownZ({-0.05, 0.01, 0.0005, -0.0003, 0.0}), 1e-6);
}

TEST(Camera, DistortionRoundTripStrongBarrel) {
  ExpectRoundTrip(LookingDownZ({-0.28, 0.09, 0.001, -0.001, -0.01}), 1e-3);
}

TEST(Camera, DistortionRoundTripFisheye) {
  ExpectRoundTrip(LookingDownZ({0.05, -0.01, 0.002, -0.001, 0.0}, true), 1e-6);
}

TEST(Camera, UndistortRecoversTheNormalisedPoint) {
  Camera c = LookingDownZ({-0.07, 0.02, 0.0004, 0.0002, 0.0});
  const std::vector<Eigen::Vector3d> points = {{0.0, 0.0, 3.0}, {1.1, -0.6, 2.5}, {-1.4, 0.7, 3.2}};
  std::vector<Eigen::Vector2d> pixels(points.size()), normalized(points.size());
  ProjectPoints(c, points, pixels);
  UndistortPoints(c, pixels, normalized);
  for (size_t i = 0; i < points.size(); ++i) {
    EXPECT_LT((normalized[i] - points[i].head<2>() / points[i].z()).norm() * c.fx, 1e-6);
  }
}

TEST(Camera, CentreIsWhereTheCameraStands) {
  const Rig rig = test::TestRing(8, 4.5);
  for (const Camera& c : rig.cameras) {
    const Eigen::Vector3d centre = c.Centre();
    EXPECT_NEAR(std::hypot(centre.x(), centre.z()), 4.5, 1e-9);
    EXPECT_NEAR(centre.y(), 2.2, 1e-9);
    // The optical axis points at the target (0, 1, 0).
    const Eigen::Vector3d axis = c.Rotation().row(2).transpose();
    EXPECT_LT((axis - (Eigen::Vector3d(0, 1, 0) - centre).normalized()).norm(), 1e-9);
    // x_in_cam = R x_in_world + t puts the centre at the origin.
    EXPECT_LT((c.Rotation() * centre + c.translation_m).norm(), 1e-9);
  }
}

TEST(Camera, SetRotationInvertsRotation) {
  Camera c;
  for (const Eigen::Vector3d& r :
       {Eigen::Vector3d(0.3, -1.2, 2.0), Eigen::Vector3d(0, 0, 3.1), Eigen::Vector3d(1e-9, 0, 0)}) {
    c.rotation_rodrigues = r;
    const Eigen::Matrix3d R = c.Rotation();
    Camera d;
    SetRotation(R, &d);
    EXPECT_LT((d.Rotation() - R).norm(), 1e-12);
  }
}

TEST(Camera, ValidateNamesTheCameraAndField) {
  Camera c = LookingDownZ({0, 0, 0, 0, 0});
  c.name = "left";
  EXPECT_NO_THROW(ValidateCamera(c, "rig.toml"));
  Camera bad = c;
  bad.fy = -3.0;
  try {
    ValidateCamera(bad, "rig.toml", 7);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_EQ(e.line(), 7);
    EXPECT_NE(std::string(e.what()).find("camera 'left': matrix"), std::string::npos) << e.what();
  }
  bad = c;
  bad.translation_m.y() = std::nan("");
  EXPECT_THROW(ValidateCamera(bad, "rig.toml"), InputError);
  bad = c;
  bad.width = 0;
  EXPECT_THROW(ValidateCamera(bad, "rig.toml"), InputError);
  bad = c;
  bad.num_distortion = 3;
  EXPECT_THROW(ValidateCamera(bad, "rig.toml"), InputError);
}

}  // namespace
}  // namespace mocap
