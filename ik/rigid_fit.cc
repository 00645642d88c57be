#include "ik/rigid_fit.h"

#include <Eigen/SVD>
#include <cmath>

#include "ik/input_error.h"

namespace mocap {
namespace {

bool Counts(double w) { return std::isfinite(w) && w > 0; }

// R minimising sum w |R a - b|^2 from H = sum w a b^T = U S V^T: R = V diag(1, 1, d) U^T.
Eigen::Matrix3d KabschRotation(const Eigen::Matrix3d& H) {
  const Eigen::JacobiSVD<Eigen::Matrix3d> svd(H, Eigen::ComputeFullU | Eigen::ComputeFullV);
  Eigen::Vector3d d(1, 1, 1);
  if ((svd.matrixV() * svd.matrixU().transpose()).determinant() < 0) d[2] = -1;
  return svd.matrixV() * d.asDiagonal() * svd.matrixU().transpose();
}

}  // namespace

std::optional<RigidTransform> FitRigid(Span<const Eigen::Vector3d> a, Span<const Eigen::Vector3d> b,
                                       Span<const double> weights, double min_spread) {
  MOCAP_CHECK(a.size() == b.size() && a.size() == weights.size());
  double total = 0;
  int count = 0;
  Eigen::Vector3d mean_a = Eigen::Vector3d::Zero(), mean_b = Eigen::Vector3d::Zero();
  for (size_t k = 0; k < a.size(); ++k) {
    if (!Counts(weights[k])) continue;
    total += weights[k];
    mean_a += weights[k] * a[k];
    mean_b += weights[k] * b[k];
    ++count;
  }
  if (count < 3) return std::nullopt;
  mean_a /= total;
  mean_b /= total;
  Eigen::Matrix3d H = Eigen::Matrix3d::Zero();
  Eigen::Matrix3d spread = Eigen::Matrix3d::Zero();
  for (size_t k = 0; k < a.size(); ++k) {
    if (!Counts(weights[k])) continue;
    const Eigen::Vector3d da = a[k] - mean_a;
    H += weights[k] * da * (b[k] - mean_b).transpose();
    spread += weights[k] * da * da.transpose();
  }
  const Eigen::Vector3d sigma = Eigen::JacobiSVD<Eigen::Matrix3d>(spread).singularValues();
  if (!(sigma[1] > min_spread * sigma[0])) return std::nullopt;
  RigidTransform fit;
  fit.rotation = KabschRotation(H);
  fit.translation = mean_b - fit.rotation * mean_a;
  return fit;
}

Eigen::Matrix3d FitRotation(Span<const Eigen::Vector3d> a, Span<const Eigen::Vector3d> b,
                            Span<const double> weights, double min_spread) {
  MOCAP_CHECK(a.size() == b.size() && a.size() == weights.size());
  Eigen::Matrix3d H = Eigen::Matrix3d::Zero();
  Eigen::Matrix3d spread = Eigen::Matrix3d::Zero();
  Eigen::Vector3d sum_a = Eigen::Vector3d::Zero(), sum_b = Eigen::Vector3d::Zero();
  for (size_t k = 0; k < a.size(); ++k) {
    if (!Counts(weights[k])) continue;
    H += weights[k] * a[k] * b[k].transpose();
    spread += weights[k] * a[k] * a[k].transpose();
    sum_a += weights[k] * a[k];
    sum_b += weights[k] * b[k];
  }
  const Eigen::Vector3d sigma = Eigen::JacobiSVD<Eigen::Matrix3d>(spread).singularValues();
  if (!(sigma[0] > 0)) return Eigen::Matrix3d::Identity();
  if (sigma[1] > min_spread * sigma[0]) return KabschRotation(H);
  if (sum_a.norm() == 0 || sum_b.norm() == 0) return Eigen::Matrix3d::Identity();
  return Eigen::Quaterniond::FromTwoVectors(sum_a, sum_b).toRotationMatrix();
}

}  // namespace mocap
