// Cost functions of the IK solve (private to ik/: includes Ceres).
//
// Pose parameters. The free root's translation t (metres, in the root's parent frame) and,
// for every solved joint j, an increment delta_j on its warm-start rotation:
//   R_j = R0_j * Exp(delta_j)
// so the solve never sees Euler angles (no gimbal lock) and the prior toward the warm start
// is simply |delta_j|^2. Optional per-bone length scales s_g multiply the translations.
//
// A keypoint bound to joint b with offset o (metres, b's frame) sits at
//   p = x_b + W_b * o,  x_i = x_parent + W_parent * (s_g(i) * t_i),  W_i = W_parent * R_i,
// starting from the fixed world transform of the root's parent (x_base, W_base), where the
// root's translation is the parameter t.
#pragma once

#include <ceres/ceres.h>
#include <ceres/rotation.h>

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <memory>
#include <vector>

namespace mocap::internal {

// [v]_x with [v]_x * u = v x u.
Eigen::Matrix3d Skew(const Eigen::Vector3d& v);
// Rodrigues: the rotation by |v| radians about v / |v|.
Eigen::Matrix3d ExpSo3(const Eigen::Vector3d& v);
// Right Jacobian of SO(3): Exp(v + dv) ~= Exp(v) * Exp(RightJacobianSo3(v) * dv).
Eigen::Matrix3d RightJacobianSo3(const Eigen::Vector3d& v);
// Inverse of ExpSo3 for a rotation matrix (angle in [0, pi]).
Eigen::Vector3d LogSo3(const Eigen::Matrix3d& R);

// Per-joint data the keypoint costs read; owned by the solver and updated between solves
// (never during one).
struct ChainState {
  std::vector<Eigen::Matrix3d> rotation0;      // R0_j, local (identity where not solved)
  std::vector<Eigen::Vector3d> translation_m;  // t_j, parent_from_joint translation, metres
  Eigen::Matrix3d base_rotation = Eigen::Matrix3d::Identity();  // W_base (root's parent)
  Eigen::Vector3d base_position = Eigen::Vector3d::Zero();      // x_base
};

// One joint on the path from the free root (link 0) down to a keypoint's joint.
struct ChainLink {
  int joint = -1;
  int rotation_block = -1;  // parameter block of delta_j, or -1: R_j = R0_j fixed
  int scale_block = -1;     // parameter block of s_g (link 0 never has one), or -1: s = 1
};

// The parameter blocks of one keypoint cost: block 0 is the root translation (3); then the
// links' rotation blocks (3 each) and scale blocks (1 each), numbered as the links say.
struct ChainLayout {
  std::vector<ChainLink> links;
  std::vector<int> block_sizes;
};

// Residual of one keypoint: r = p(t, delta, s) - y (metres), with the analytic Jacobians
//   dr/dt       = W_base
//   dr/ddelta_i = -[p - x_i]_x * W_i * Jr(delta_i)
//   dr/ds_g     = sum over links i with scale g of W_parent(i) * t_i.
// An inactive cost (missing keypoint) has zero residual and Jacobian, so one Ceres problem
// serves every frame.
class KeypointCost : public ceres::CostFunction {
 public:
  static constexpr int kMaxLinks = 32;

  KeypointCost(const ChainState* state, ChainLayout layout, const Eigen::Vector3d& offset_m);

  void set_target(const Eigen::Vector3d& target_m) { target_m_ = target_m; }
  void set_active(bool active) { active_ = active; }
  bool active() const { return active_; }
  const ChainLayout& layout() const { return layout_; }

  bool Evaluate(double const* const* parameters, double* residuals,
                double** jacobians) const override;

 private:
  const ChainState* state_;
  ChainLayout layout_;
  Eigen::Vector3d offset_m_;
  Eigen::Vector3d target_m_ = Eigen::Vector3d::Zero();
  bool active_ = true;
};

// The same residual as KeypointCost in templated form, for automatic differentiation (the
// reference its analytic Jacobians are tested against).
class KeypointResidual {
 public:
  KeypointResidual(const ChainState* state, ChainLayout layout, const Eigen::Vector3d& offset_m,
                   const Eigen::Vector3d& target_m)
      : state_(state), layout_(std::move(layout)), offset_m_(offset_m), target_m_(target_m) {}

  template <typename T>
  bool operator()(T const* const* parameters, T* residuals) const {
    using Mat3 = Eigen::Matrix<T, 3, 3>;
    using Vec3 = Eigen::Matrix<T, 3, 1>;
    Mat3 W = state_->base_rotation.cast<T>();
    Vec3 x = state_->base_position.cast<T>();
    for (size_t i = 0; i < layout_.links.size(); ++i) {
      const ChainLink& link = layout_.links[i];
      Vec3 t;
      if (i == 0) {
        t = Eigen::Map<const Vec3>(parameters[0]);
      } else {
        t = state_->translation_m[link.joint].cast<T>();
        if (link.scale_block >= 0) t *= parameters[link.scale_block][0];
      }
      x += W * t;
      Mat3 R = state_->rotation0[link.joint].cast<T>();
      if (link.rotation_block >= 0) {
        Mat3 exp_delta;
        ceres::AngleAxisToRotationMatrix(parameters[link.rotation_block], exp_delta.data());
        R = R * exp_delta;
      }
      W = W * R;
    }
    const Vec3 p = x + W * offset_m_.cast<T>();
    for (int a = 0; a < 3; ++a) residuals[a] = p[a] - T(target_m_[a]);
    return true;
  }

  static ceres::CostFunction* Create(const ChainState* state, const ChainLayout& layout,
                                     const Eigen::Vector3d& offset_m,
                                     const Eigen::Vector3d& target_m);

 private:
  const ChainState* state_;
  ChainLayout layout_;
  Eigen::Vector3d offset_m_;
  Eigen::Vector3d target_m_;
};

// Weak pull toward the warm start: r = sqrt(w) * delta (delta = Log(R0^T R), radians).
// The weight is read through a pointer so the solver can change it between solves.
struct RotationPrior {
  explicit RotationPrior(const double* sqrt_weight) : sqrt_weight(sqrt_weight) {}

  template <typename T>
  bool operator()(const T* delta, T* residuals) const {
    for (int a = 0; a < 3; ++a) residuals[a] = *sqrt_weight * delta[a];
    return true;
  }

  static ceres::CostFunction* Create(const double* sqrt_weight) {
    return new ceres::AutoDiffCostFunction<RotationPrior, 3, 3>(new RotationPrior(sqrt_weight));
  }

  const double* sqrt_weight;
};

// A joint's twist about its bone stays near the rest pose's: r = sqrt(w) * twist angle of
// rest^-1 * R0 * Exp(delta) about `axis` (the child's offset direction, joint frame). Where
// the keypoints pin both ends of a bone and nothing else, that twist is free (the child
// compensates it); without this term it drifts away from anything a body does.
struct TwistPrior {
  TwistPrior(const double* sqrt_weight, const std::vector<Eigen::Matrix3d>* rotation0,
             const std::vector<Eigen::Quaterniond>* rest,
             int joint, const Eigen::Vector3d& axis)
      : sqrt_weight(sqrt_weight), rotation0(rotation0), rest(rest), joint(joint), axis(axis) {}

  template <typename T>
  bool operator()(const T* delta, T* residual) const {
    const Eigen::Quaterniond a =
        (*rest)[joint].conjugate() * Eigen::Quaterniond((*rotation0)[joint]).normalized();
    T qd[4];  // w, x, y, z
    ceres::AngleAxisToQuaternion(delta, qd);
    T w = a.w() * qd[0] - a.x() * qd[1] - a.y() * qd[2] - a.z() * qd[3];
    const T x = a.w() * qd[1] + a.x() * qd[0] + a.y() * qd[3] - a.z() * qd[2];
    const T y = a.w() * qd[2] - a.x() * qd[3] + a.y() * qd[0] + a.z() * qd[1];
    const T z = a.w() * qd[3] + a.x() * qd[2] - a.y() * qd[1] + a.z() * qd[0];
    T d = x * axis.x() + y * axis.y() + z * axis.z();
    if (w < T(0)) {  // q and -q are one rotation: take the one with w >= 0
      w = -w;
      d = -d;
    }
    residual[0] = *sqrt_weight * T(2) * atan2(d, w);
    return true;
  }

  static ceres::CostFunction* Create(
      const double* sqrt_weight, const std::vector<Eigen::Matrix3d>* rotation0,
      const std::vector<Eigen::Quaterniond>* rest,
      int joint, const Eigen::Vector3d& axis) {
    return new ceres::AutoDiffCostFunction<TwistPrior, 1, 3>(
        new TwistPrior(sqrt_weight, rotation0, rest, joint, axis));
  }

  const double* sqrt_weight;
  const std::vector<Eigen::Matrix3d>* rotation0;
  const std::vector<Eigen::Quaterniond>* rest;
  int joint;
  Eigen::Vector3d axis;
};

// Bone lengths stay near the skeleton's: r = sqrt(w) * (s - 1).
struct ScalePrior {
  explicit ScalePrior(double sqrt_weight) : sqrt_weight(sqrt_weight) {}

  template <typename T>
  bool operator()(const T* scale, T* residual) const {
    residual[0] = sqrt_weight * (scale[0] - 1.0);
    return true;
  }

  static ceres::CostFunction* Create(double sqrt_weight) {
    return new ceres::AutoDiffCostFunction<ScalePrior, 1, 1>(new ScalePrior(sqrt_weight));
  }

  double sqrt_weight;
};

// rho(s) = weight * kernel(s), s = |r|^2 in m^2: Ceres' Huber or Cauchy loss with scale a
// (metres), or the plain square. The weight (a keypoint's confidence) changes from frame to
// frame, in place: ceres::ScaledLoss fixes its weight at construction, so a LossFunctionWrapper
// would need a new ScaledLoss per keypoint and frame.
class WeightedRobustLoss : public ceres::LossFunction {
 public:
  enum class Kernel { kSquared, kHuber, kCauchy };

  WeightedRobustLoss(Kernel kernel, double scale_m);
  void set_weight(double weight) { weight_ = weight; }
  void Evaluate(double s, double rho[3]) const override;

 private:
  std::unique_ptr<ceres::LossFunction> kernel_;  // null: the plain square
  double weight_ = 1.0;
};

}  // namespace mocap::internal
