#include "ik/ik_cost.h"

#include <cmath>

#include "ik/input_error.h"

namespace mocap::internal {

Eigen::Matrix3d Skew(const Eigen::Vector3d& v) {
  Eigen::Matrix3d S;
  S << 0, -v.z(), v.y(), v.z(), 0, -v.x(), -v.y(), v.x(), 0;
  return S;
}

Eigen::Matrix3d ExpSo3(const Eigen::Vector3d& v) {
  const double theta2 = v.squaredNorm();
  const Eigen::Matrix3d S = Skew(v);
  double a, b;  // R = I + a [v]_x + b [v]_x^2
  if (theta2 < 1e-10) {
    a = 1.0 - theta2 / 6.0;
    b = 0.5 - theta2 / 24.0;
  } else {
    const double theta = std::sqrt(theta2);
    a = std::sin(theta) / theta;
    b = (1.0 - std::cos(theta)) / theta2;
  }
  return Eigen::Matrix3d::Identity() + a * S + b * S * S;
}

Eigen::Matrix3d RightJacobianSo3(const Eigen::Vector3d& v) {
  const double theta2 = v.squaredNorm();
  const Eigen::Matrix3d S = Skew(v);
  double a, b;  // Jr = I - a [v]_x + b [v]_x^2
  if (theta2 < 1e-10) {
    a = 0.5 - theta2 / 24.0;
    b = 1.0 / 6.0 - theta2 / 120.0;
  } else {
    const double theta = std::sqrt(theta2);
    a = (1.0 - std::cos(theta)) / theta2;
    b = (theta - std::sin(theta)) / (theta2 * theta);
  }
  return Eigen::Matrix3d::Identity() - a * S + b * S * S;
}

Eigen::Vector3d LogSo3(const Eigen::Matrix3d& R) {
  const Eigen::AngleAxisd aa(R);
  return aa.axis() * aa.angle();
}

KeypointCost::KeypointCost(const ChainState* state, ChainLayout layout,
                           const Eigen::Vector3d& offset_m)
    : state_(state), layout_(std::move(layout)), offset_m_(offset_m) {
  MOCAP_CHECK(!layout_.links.empty() && layout_.links.size() <= kMaxLinks);
  MOCAP_CHECK(!layout_.block_sizes.empty() && layout_.block_sizes[0] == 3);
  MOCAP_CHECK(layout_.links[0].scale_block < 0);
  set_num_residuals(3);
  *mutable_parameter_block_sizes() = layout_.block_sizes;
}

bool KeypointCost::Evaluate(double const* const* parameters, double* residuals,
                            double** jacobians) const {
  using RowMajor3 = Eigen::Matrix<double, 3, 3, Eigen::RowMajor>;
  const std::vector<int>& sizes = layout_.block_sizes;
  if (!active_) {
    std::fill(residuals, residuals + 3, 0.0);
    if (jacobians) {
      for (size_t b = 0; b < sizes.size(); ++b) {
        if (jacobians[b]) std::fill(jacobians[b], jacobians[b] + 3 * sizes[b], 0.0);
      }
    }
    return true;
  }

  // Forward along the chain, keeping what the Jacobians need.
  const int n = static_cast<int>(layout_.links.size());
  std::array<Eigen::Matrix3d, kMaxLinks> world_rotation;  // W_i
  std::array<Eigen::Vector3d, kMaxLinks> world_position;  // x_i
  std::array<Eigen::Vector3d, kMaxLinks> scaled_step;     // W_parent(i) * t_i (unscaled t)
  Eigen::Matrix3d W = state_->base_rotation;
  Eigen::Vector3d x = state_->base_position;
  for (int i = 0; i < n; ++i) {
    const ChainLink& link = layout_.links[i];
    if (i == 0) {
      x += W * Eigen::Map<const Eigen::Vector3d>(parameters[0]);
    } else {
      scaled_step[i] = W * state_->translation_m[link.joint];
      x +=
          link.scale_block >= 0 ? parameters[link.scale_block][0] * scaled_step[i] : scaled_step[i];
    }
    if (link.rotation_block >= 0) {
      W = W * state_->rotation0[link.joint] *
          ExpSo3(Eigen::Map<const Eigen::Vector3d>(parameters[link.rotation_block]));
    } else {
      W = W * state_->rotation0[link.joint];
    }
    world_rotation[i] = W;
    world_position[i] = x;
  }
  const Eigen::Vector3d p = x + W * offset_m_;
  Eigen::Map<Eigen::Vector3d> residual(residuals);
  residual = p - target_m_;
  if (!jacobians) return true;

  if (jacobians[0]) {
    Eigen::Map<RowMajor3> J(jacobians[0]);
    J = state_->base_rotation;
  }
  for (int b = 1; b < static_cast<int>(sizes.size()); ++b) {
    if (jacobians[b]) std::fill(jacobians[b], jacobians[b] + 3 * sizes[b], 0.0);
  }
  for (int i = 0; i < n; ++i) {
    const ChainLink& link = layout_.links[i];
    if (link.rotation_block >= 0 && jacobians[link.rotation_block]) {
      const Eigen::Map<const Eigen::Vector3d> delta(parameters[link.rotation_block]);
      Eigen::Map<RowMajor3> J(jacobians[link.rotation_block]);
      J = -Skew(p - world_position[i]) * world_rotation[i] * RightJacobianSo3(delta);
    }
    if (link.scale_block >= 0 && jacobians[link.scale_block]) {
      Eigen::Map<Eigen::Vector3d> J(jacobians[link.scale_block]);
      J += scaled_step[i];
    }
  }
  return true;
}

ceres::CostFunction* KeypointResidual::Create(const ChainState* state, const ChainLayout& layout,
                                              const Eigen::Vector3d& offset_m,
                                              const Eigen::Vector3d& target_m) {
  auto* cost = new ceres::DynamicAutoDiffCostFunction<KeypointResidual, 4>(
      new KeypointResidual(state, layout, offset_m, target_m));
  for (int size : layout.block_sizes) cost->AddParameterBlock(size);
  cost->SetNumResiduals(3);
  return cost;
}

WeightedRobustLoss::WeightedRobustLoss(Kernel kernel, double scale_m) {
  switch (kernel) {
    case Kernel::kSquared:
      break;
    case Kernel::kHuber:
      kernel_ = std::make_unique<ceres::HuberLoss>(scale_m);
      break;
    case Kernel::kCauchy:
      kernel_ = std::make_unique<ceres::CauchyLoss>(scale_m);
      break;
  }
}

void WeightedRobustLoss::Evaluate(double s, double rho[3]) const {
  if (kernel_) {
    kernel_->Evaluate(s, rho);
  } else {
    rho[0] = s;
    rho[1] = 1.0;
    rho[2] = 0.0;
  }
  for (int n = 0; n < 3; ++n) rho[n] *= weight_;
}

}  // namespace mocap::internal
