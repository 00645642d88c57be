#include "ik/rotation.h"

#include <gtest/gtest.h>

#include <random>

namespace mocap {
namespace {

Eigen::Quaterniond RandomQuat(std::mt19937& rng) {
  std::normal_distribution<double> n;
  return Eigen::Quaterniond(n(rng), n(rng), n(rng), n(rng)).normalized();
}

TEST(EulerOrder, NamesAndAxesRoundTrip) {
  for (EulerOrder order : kAllEulerOrders) {
    const auto axes = EulerAxes(order);
    EXPECT_EQ(EulerOrderFromAxes(axes[0], axes[1], axes[2]), order);
    EXPECT_EQ(EulerOrderFromName(EulerOrderName(order)), order);
  }
  EXPECT_FALSE(EulerOrderFromAxes(0, 0, 1).has_value());
  EXPECT_EQ(EulerOrderName(EulerOrder::kZXY), "ZXY");
}

TEST(Euler, ComposesInListedOrder) {
  // ZXY: R = Rz(a) * Rx(b) * Ry(c); a 90-degree Z after a 90-degree X sends y to x... check
  // against the explicit product.
  const Eigen::Vector3d angles(30, 45, -60);
  const Eigen::Matrix3d expected = Eigen::AngleAxisd(30 * M_PI / 180, Eigen::Vector3d::UnitZ()) *
                                   Eigen::AngleAxisd(45 * M_PI / 180, Eigen::Vector3d::UnitX()) *
                                   Eigen::AngleAxisd(-60 * M_PI / 180, Eigen::Vector3d::UnitY()).toRotationMatrix();
  EXPECT_TRUE(MatrixFromEuler(angles, EulerOrder::kZXY).isApprox(expected, 1e-12));
  EXPECT_TRUE(QuatFromEuler(angles, EulerOrder::kZXY).toRotationMatrix().isApprox(expected, 1e-12));
}

TEST(Euler, RandomRotationsRoundTripInEveryOrder) {
  std::mt19937 rng(1);
  for (EulerOrder order : kAllEulerOrders) {
    for (int n = 0; n < 2000; ++n) {
      const Eigen::Quaterniond q = RandomQuat(rng);
      const Eigen::Vector3d angles = EulerFromQuat(q, order);
      EXPECT_LE(std::abs(angles[1]), 90.0 + 1e-9);
      EXPECT_LT(GeodesicDistanceDeg(QuatFromEuler(angles, order), q), 1e-7)
          << EulerOrderName(order) << " " << angles.transpose();
    }
  }
}

TEST(Euler, NearGimbalLockRoundTrips) {
  std::mt19937 rng(2);
  std::uniform_real_distribution<double> any(-180, 180), tiny(-1e-3, 1e-3);
  for (EulerOrder order : kAllEulerOrders) {
    for (double middle : {90.0, -90.0, 89.999, -89.9999, 90.0 - 1e-7}) {
      for (int n = 0; n < 200; ++n) {
        const Eigen::Vector3d angles(any(rng), middle + tiny(rng) * (n % 2), any(rng));
        const Eigen::Quaterniond q = QuatFromEuler(angles, order);
        EXPECT_LT(GeodesicDistanceDeg(QuatFromEuler(EulerFromQuat(q, order), order), q), 1e-5) << EulerOrderName(order) << " " << angles.transpose() << " -> " << EulerFromQuat(q, order).transpose();
        const Eigen::Vector3d near = EulerFromQuatNear(q, order, angles);
        EXPECT_LT(GeodesicDistanceDeg(QuatFromEuler(near, order), q), 1e-5);
      }
    }
  }
}

TEST(Euler, NearestSolutionFollowsPreviousFrame) {
  // A rotation sweeping far past 180 degrees about Y in ZXY order: the near-extraction
  // must track it without wrapping back.
  Eigen::Vector3d previous(10, 20, 0);
  for (double y = 0; y <= 720; y += 7) {
    const Eigen::Vector3d truth(10, 20, y);
    const Eigen::Vector3d got = EulerFromQuatNear(QuatFromEuler(truth, EulerOrder::kZXY), EulerOrder::kZXY, previous);
    EXPECT_NEAR((got - truth).norm(), 0.0, 1e-6) << y;
    previous = got;
  }
}

TEST(Euler, NearPicksTheOtherBranchWhenCloser) {
  // (a, b, c) and (a+180, 180-b, c+180) are the same rotation; near the second, get the second.
  const Eigen::Vector3d second(190, 100, 200);
  const Eigen::Quaterniond q = QuatFromEuler(second, EulerOrder::kXYZ);
  const Eigen::Vector3d got = EulerFromQuatNear(q, EulerOrder::kXYZ, Eigen::Vector3d(185, 95, 205));
  EXPECT_NEAR((got - second).norm(), 0.0, 1e-6);
}

TEST(AxisAngle, RoundTripAndSmallAngles) {
  std::mt19937 rng(3);
  for (int n = 0; n < 1000; ++n) {
    const Eigen::Quaterniond q = RandomQuat(rng);
    const Eigen::Vector3d v = AxisAngleFromQuat(q);
    EXPECT_LE(v.norm(), M_PI + 1e-12);
    EXPECT_LT(GeodesicDistanceDeg(QuatFromAxisAngle(v), q), 1e-8);
  }
  const Eigen::Vector3d tiny(1e-14, -2e-14, 3e-14);
  EXPECT_TRUE(AxisAngleFromQuat(QuatFromAxisAngle(tiny)).isApprox(tiny, 1e-6));
}

TEST(Rot6d, RoundTripAndProjection) {
  std::mt19937 rng(4);
  for (int n = 0; n < 500; ++n) {
    const Eigen::Matrix3d R = RandomQuat(rng).toRotationMatrix();
    EXPECT_TRUE(MatrixFromRot6d(Rot6dFromMatrix(R)).isApprox(R, 1e-12));
  }
  // A perturbed 6D vector still maps to a proper rotation.
  Rot6d r6;
  r6 << 2, 0.1, 0, 0.3, 1.5, 0.2;
  const Eigen::Matrix3d R = MatrixFromRot6d(r6);
  EXPECT_TRUE((R.transpose() * R).isIdentity(1e-12));
  EXPECT_NEAR(R.determinant(), 1.0, 1e-12);
}

TEST(Geodesic, KnownAngles) {
  const Eigen::Quaterniond a = QuatFromEuler({0, 0, 0}, EulerOrder::kXYZ);
  EXPECT_NEAR(GeodesicDistanceDeg(a, QuatFromEuler({0, 30, 0}, EulerOrder::kXYZ)), 30.0, 1e-9);
  EXPECT_NEAR(GeodesicDistanceDeg(a, QuatFromEuler({0, 0, 180}, EulerOrder::kXYZ)), 180.0, 1e-9);
  // q and -q are the same rotation.
  const Eigen::Quaterniond b = QuatFromEuler({10, 20, 30}, EulerOrder::kZXY);
  EXPECT_NEAR(GeodesicDistanceDeg(b, Eigen::Quaterniond(-b.coeffs())), 0.0, 1e-9);
}

TEST(Wrap, IntoHalfOpenRange) {
  EXPECT_DOUBLE_EQ(WrapDeg(180), 180);
  EXPECT_DOUBLE_EQ(WrapDeg(-180), 180);
  EXPECT_DOUBLE_EQ(WrapDeg(190), -170);
  EXPECT_DOUBLE_EQ(WrapDeg(-725), -5);
  EXPECT_DOUBLE_EQ(WrapDeg(0), 0);
}

TEST(Unwrap, RemovesTurnJumpsWithStride) {
  // Two interleaved channels; the first crosses +-180 twice.
  std::vector<double> v = {170, 0, 179, 1, -178, 2, -170, 3, 175, 4};
  UnwrapDeg(v.data(), 5, 2);
  EXPECT_DOUBLE_EQ(v[4], 182);
  EXPECT_DOUBLE_EQ(v[6], 190);
  EXPECT_DOUBLE_EQ(v[8], 175);
  EXPECT_DOUBLE_EQ(v[9], 4);  // the other channel is untouched
}

TEST(NearestSign, KeepsHemisphere) {
  const Eigen::Quaterniond p(1, 0, 0, 0);
  const Eigen::Quaterniond q(-0.9, 0.1, 0, 0);
  EXPECT_GT(NearestSign(q, p).w(), 0);
  EXPECT_LT(NearestSign(Eigen::Quaterniond(0.9, 0.1, 0, 0), Eigen::Quaterniond(-1, 0, 0, 0)).w(), 0);
}

}  // namespace
}  // namespace mocap
