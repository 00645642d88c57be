#include "ik/ik_cost.h"

#include <ceres/gradient_checker.h>
#include <gtest/gtest.h>

#include <memory>
#include <random>

namespace mocap::internal {
namespace {

Eigen::Vector3d RandomVector(std::mt19937& rng, double scale) {
  std::uniform_real_distribution<double> u(-scale, scale);
  return Eigen::Vector3d(u(rng), u(rng), u(rng));
}

// A five-joint chain (root, then four links) with random warm-start rotations and offsets.
struct Chain {
  ChainState state;
  ChainLayout layout;
  std::vector<std::vector<double>> blocks;

  Chain(std::mt19937& rng, bool with_scales, bool fixed_link) {
    const int n = 5;
    for (int j = 0; j < n; ++j) {
      state.rotation0.push_back(ExpSo3(RandomVector(rng, 2.0)));
      state.translation_m.push_back(RandomVector(rng, 0.3));
    }
    state.base_rotation = ExpSo3(RandomVector(rng, 2.0));
    state.base_position = RandomVector(rng, 1.0);
    layout.block_sizes = {3};
    blocks.push_back({0.1, -0.4, 1.2});
    for (int j = 0; j < n; ++j) {
      ChainLink link;
      link.joint = j;
      if (!(fixed_link && j == 2)) {
        link.rotation_block = static_cast<int>(layout.block_sizes.size());
        layout.block_sizes.push_back(3);
        const Eigen::Vector3d delta = RandomVector(rng, 1.0);
        blocks.push_back({delta[0], delta[1], delta[2]});
      }
      layout.links.push_back(link);
    }
    if (with_scales) {
      // Links 1 and 3 share a scale (a left/right pair), link 2 has its own.
      for (int group = 0; group < 2; ++group) {
        const int block = static_cast<int>(layout.block_sizes.size());
        layout.block_sizes.push_back(1);
        blocks.push_back({0.8 + 0.3 * group});
        for (int j : group == 0 ? std::vector<int>{1, 3} : std::vector<int>{2}) {
          layout.links[j].scale_block = block;
        }
      }
    }
  }

  std::vector<const double*> pointers() const {
    std::vector<const double*> p;
    for (const auto& b : blocks) p.push_back(b.data());
    return p;
  }
};

TEST(So3, ExpLogAndRightJacobian) {
  std::mt19937 rng(7);
  for (int trial = 0; trial < 100; ++trial) {
    const Eigen::Vector3d v = RandomVector(rng, trial < 10 ? 1e-6 : 1.5);
    const Eigen::Matrix3d R = ExpSo3(v);
    EXPECT_LT((R * R.transpose() - Eigen::Matrix3d::Identity()).norm(), 1e-12);
    EXPECT_LT((LogSo3(R) - v).norm(), 1e-9);
    // Exp(v + dv) ~= Exp(v) Exp(Jr dv), column by column, central differences.
    const Eigen::Matrix3d Jr = RightJacobianSo3(v);
    for (int a = 0; a < 3; ++a) {
      const double h = 1e-6;
      const Eigen::Vector3d dv = h * Eigen::Vector3d::Unit(a);
      const Eigen::Vector3d numeric =
          (LogSo3(R.transpose() * ExpSo3(v + dv)) - LogSo3(R.transpose() * ExpSo3(v - dv))) /
          (2 * h);
      EXPECT_LT((numeric - Jr.col(a)).norm(), 1e-6) << "trial " << trial;
    }
  }
}

TEST(KeypointCost, AnalyticJacobiansMatchAutoDiff) {
  std::mt19937 rng(11);
  for (int trial = 0; trial < 20; ++trial) {
    const bool with_scales = trial % 2 == 0;
    const Chain chain(rng, with_scales, /*fixed_link=*/trial % 3 == 0);
    const Eigen::Vector3d offset = RandomVector(rng, 0.1), target = RandomVector(rng, 1.0);
    KeypointCost analytic(&chain.state, chain.layout, offset);
    analytic.set_target(target);
    std::unique_ptr<ceres::CostFunction> autodiff(
        KeypointResidual::Create(&chain.state, chain.layout, offset, target));

    const std::vector<const double*> params = chain.pointers();
    const size_t num_blocks = chain.blocks.size();
    std::vector<std::vector<double>> ja(num_blocks), jb(num_blocks);
    std::vector<double*> pa(num_blocks), pb(num_blocks);
    for (size_t b = 0; b < num_blocks; ++b) {
      ja[b].assign(3 * chain.blocks[b].size(), 0.0);
      jb[b].assign(3 * chain.blocks[b].size(), 0.0);
      pa[b] = ja[b].data();
      pb[b] = jb[b].data();
    }
    double ra[3], rb[3];
    ASSERT_TRUE(analytic.Evaluate(params.data(), ra, pa.data()));
    ASSERT_TRUE(autodiff->Evaluate(params.data(), rb, pb.data()));
    for (int i = 0; i < 3; ++i) EXPECT_NEAR(ra[i], rb[i], 1e-12);
    for (size_t b = 0; b < num_blocks; ++b) {
      for (size_t i = 0; i < ja[b].size(); ++i) {
        EXPECT_NEAR(ja[b][i], jb[b][i], 1e-10) << "trial " << trial << " block " << b;
      }
    }
  }
}

TEST(KeypointCost, PassesCeresGradientChecker) {
  std::mt19937 rng(3);
  const Chain chain(rng, /*with_scales=*/true, /*fixed_link=*/false);
  KeypointCost cost(&chain.state, chain.layout, RandomVector(rng, 0.1));
  cost.set_target(RandomVector(rng, 1.0));
  ceres::NumericDiffOptions numeric_options;
  const std::vector<const ceres::Manifold*>* no_manifolds = nullptr;
  ceres::GradientChecker checker(&cost, no_manifolds, numeric_options);
  ceres::GradientChecker::ProbeResults results;
  const std::vector<const double*> params = chain.pointers();
  EXPECT_TRUE(checker.Probe(params.data(), 1e-7, &results)) << results.error_log;
}

TEST(KeypointCost, InactiveCostIsZero) {
  std::mt19937 rng(5);
  const Chain chain(rng, /*with_scales=*/false, /*fixed_link=*/false);
  KeypointCost cost(&chain.state, chain.layout, Eigen::Vector3d(0.1, 0, 0));
  cost.set_target(Eigen::Vector3d(5, 5, 5));
  cost.set_active(false);
  std::vector<std::vector<double>> jac(chain.blocks.size(), std::vector<double>(9, 1.0));
  std::vector<double*> jp;
  for (auto& j : jac) jp.push_back(j.data());
  double r[3] = {1, 1, 1};
  const std::vector<const double*> params = chain.pointers();
  ASSERT_TRUE(cost.Evaluate(params.data(), r, jp.data()));
  for (double v : r) EXPECT_EQ(v, 0.0);
  for (const auto& j : jac) {
    for (double v : j) EXPECT_EQ(v, 0.0);
  }
}

TEST(WeightedRobustLoss, DerivativesAndWeight) {
  using Kernel = WeightedRobustLoss::Kernel;
  for (Kernel kernel : {Kernel::kSquared, Kernel::kHuber, Kernel::kCauchy}) {
    WeightedRobustLoss loss(kernel, 0.03);
    loss.set_weight(2.5);
    for (double s : {1e-5, 4e-4, 8.9e-4, 9.1e-4, 4e-3, 0.1}) {
      double rho[3], lo[3], hi[3];
      const double h = 1e-9;
      loss.Evaluate(s, rho);
      loss.Evaluate(s - h, lo);
      loss.Evaluate(s + h, hi);
      EXPECT_NEAR(rho[1], (hi[0] - lo[0]) / (2 * h), 1e-5 * std::max(1.0, std::abs(rho[1])));
      EXPECT_NEAR(rho[2], (hi[1] - lo[1]) / (2 * h), 1e-3 * std::max(1.0, std::abs(rho[2])));
    }
    // Quadratic near zero, scaled by the weight.
    double rho[3];
    loss.Evaluate(1e-8, rho);
    EXPECT_NEAR(rho[0], 2.5e-8, 1e-12);
  }
  // Huber grows linearly beyond the scale: rho(s) = 2 a sqrt(s) - a^2.
  WeightedRobustLoss huber(Kernel::kHuber, 0.03);
  double rho[3];
  huber.Evaluate(0.01, rho);
  EXPECT_NEAR(rho[0], 2 * 0.03 * 0.1 - 0.0009, 1e-12);
  // Cauchy: rho(s) = a^2 log(1 + s / a^2), times the weight.
  WeightedRobustLoss cauchy(Kernel::kCauchy, 0.03);
  cauchy.set_weight(0.5);
  cauchy.Evaluate(0.01, rho);
  EXPECT_NEAR(rho[0], 0.5 * 0.0009 * std::log(1 + 0.01 / 0.0009), 1e-12);
}

TEST(RotationPrior, ResidualIsScaledIncrement) {
  const double sqrt_weight = 0.1;
  std::unique_ptr<ceres::CostFunction> cost(RotationPrior::Create(&sqrt_weight));
  const double delta[3] = {0.2, -0.4, 1.0};
  const double* params[] = {delta};
  double r[3];
  ASSERT_TRUE(cost->Evaluate(params, r, nullptr));
  EXPECT_DOUBLE_EQ(r[0], 0.02);
  EXPECT_DOUBLE_EQ(r[1], -0.04);
  EXPECT_DOUBLE_EQ(r[2], 0.1);
}

}  // namespace
}  // namespace mocap::internal
