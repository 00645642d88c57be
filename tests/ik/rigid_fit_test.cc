#include "ik/rigid_fit.h"

#include <gtest/gtest.h>

#include <random>

namespace mocap {
namespace {

TEST(FitRigid, RecoversATransformFromNoisyWeightedPoints) {
  std::mt19937 rng(2);
  std::normal_distribution<double> n(0, 1);
  const Eigen::Matrix3d R =
      Eigen::AngleAxisd(2.5, Eigen::Vector3d(1, -2, 0.5).normalized()).toRotationMatrix();
  const Eigen::Vector3d t(3, -1, 7);
  std::vector<Eigen::Vector3d> a, b;
  std::vector<double> w;
  for (int k = 0; k < 12; ++k) {
    a.emplace_back(n(rng), n(rng), n(rng));
    b.push_back(R * a.back() + t + 1e-3 * Eigen::Vector3d(n(rng), n(rng), n(rng)));
    w.push_back(k == 0 ? 0.0 : 1.0 + 0.1 * k);
  }
  b[0] += Eigen::Vector3d(100, 100, 100);  // weight 0: ignored
  const auto fit = FitRigid(a, b, w);
  ASSERT_TRUE(fit.has_value());
  EXPECT_LT((fit->rotation - R).norm(), 5e-3);
  EXPECT_LT((fit->translation - t).norm(), 5e-3);
  EXPECT_NEAR(fit->rotation.determinant(), 1.0, 1e-12);
}

TEST(FitRigid, RefusesCollinearOrTooFewPoints) {
  std::vector<Eigen::Vector3d> a = {{0, 0, 0}, {1, 0, 0}, {2, 0, 0}, {3, 0, 0}};
  std::vector<Eigen::Vector3d> b = a;
  std::vector<double> w(4, 1.0);
  EXPECT_FALSE(FitRigid(a, b, w).has_value());
  a[3] = {0, 1, 0};
  b = a;
  EXPECT_TRUE(FitRigid(a, b, w).has_value());
  w = {1, 1, 0, 0};
  EXPECT_FALSE(FitRigid(a, b, w).has_value());
}

TEST(FitRotation, SingleDirectionGivesTheSmallestTurn) {
  std::vector<Eigen::Vector3d> a = {{1, 0, 0}}, b = {{0, 2, 0}};
  std::vector<double> w = {1.0};
  const Eigen::Matrix3d R = FitRotation(a, b, w);
  EXPECT_LT((R * Eigen::Vector3d::UnitX() - Eigen::Vector3d::UnitY()).norm(), 1e-12);
  // The axis is the cross product: Z stays put.
  EXPECT_LT((R * Eigen::Vector3d::UnitZ() - Eigen::Vector3d::UnitZ()).norm(), 1e-12);
}

TEST(FitRotation, SeveralDirectionsGiveTheFullRotation) {
  const Eigen::Matrix3d R =
      Eigen::AngleAxisd(1.2, Eigen::Vector3d(0.3, 1, -0.2).normalized()).toRotationMatrix();
  std::vector<Eigen::Vector3d> a = {{1, 0, 0}, {0, 1, 0}, {0.5, 0.5, 1}}, b;
  for (const auto& v : a) b.push_back(R * v);
  std::vector<double> w = {1, 1, 1};
  EXPECT_LT((FitRotation(a, b, w) - R).norm(), 1e-9);
}

}  // namespace
}  // namespace mocap
