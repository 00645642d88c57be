#include "ik/rotation.h"

#include <cmath>

namespace mocap {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kDegPerRad = 180.0 / kPi;
constexpr double kRadPerDeg = kPi / 180.0;

// +1 when (i, j, k) is a cyclic (even) permutation of (0, 1, 2), -1 otherwise.
int Parity(const std::array<int, 3>& a) { return ((a[1] - a[0] + 3) % 3 == 1) ? 1 : -1; }

}  // namespace

double NearestTurn(double angle, double near) {
  return angle + 360.0 * std::round((near - angle) / 360.0);
}

std::array<int, 3> EulerAxes(EulerOrder order) {
  switch (order) {
    case EulerOrder::kXYZ: return {0, 1, 2};
    case EulerOrder::kXZY: return {0, 2, 1};
    case EulerOrder::kYXZ: return {1, 0, 2};
    case EulerOrder::kYZX: return {1, 2, 0};
    case EulerOrder::kZXY: return {2, 0, 1};
    case EulerOrder::kZYX: return {2, 1, 0};
  }
  return {0, 1, 2};
}

std::string EulerOrderName(EulerOrder order) {
  std::string name;
  for (int axis : EulerAxes(order)) name += static_cast<char>('X' + axis);
  return name;
}

std::optional<EulerOrder> EulerOrderFromAxes(int a0, int a1, int a2) {
  for (EulerOrder order : kAllEulerOrders) {
    if (EulerAxes(order) == std::array<int, 3>{a0, a1, a2}) return order;
  }
  return std::nullopt;
}

std::optional<EulerOrder> EulerOrderFromName(std::string_view name) {
  for (EulerOrder order : kAllEulerOrders) {
    if (EulerOrderName(order) == name) return order;
  }
  return std::nullopt;
}

Eigen::Matrix3d AxisRotation(int axis, double angle_deg) {
  return Eigen::AngleAxisd(angle_deg * kRadPerDeg, Eigen::Vector3d::Unit(axis)).toRotationMatrix();
}

Eigen::Matrix3d MatrixFromEuler(const Eigen::Vector3d& angles_deg, EulerOrder order) {
  const auto axes = EulerAxes(order);
  return AxisRotation(axes[0], angles_deg[0]) * AxisRotation(axes[1], angles_deg[1]) *
         AxisRotation(axes[2], angles_deg[2]);
}

Eigen::Quaterniond QuatFromEuler(const Eigen::Vector3d& angles_deg, EulerOrder order) {
  const auto axes = EulerAxes(order);
  Eigen::Quaterniond q = Eigen::Quaterniond::Identity();
  for (int n = 0; n < 3; ++n) {
    q = q * Eigen::Quaterniond(
                Eigen::AngleAxisd(angles_deg[n] * kRadPerDeg, Eigen::Vector3d::Unit(axes[n])));
  }
  return q;
}

namespace {

// Solves R = R_i(a) R_j(b) R_k(c). When the middle angle is at +-90 degrees, `last_deg`
// (if given) fixes c; otherwise c = 0.
Eigen::Vector3d ExtractEuler(const Eigen::Matrix3d& R, EulerOrder order, const double* last_deg) {
  const auto axes = EulerAxes(order);
  const int i = axes[0], j = axes[1], k = axes[2];
  const double s = Parity(axes);
  const double sin_b = std::clamp(s * R(i, k), -1.0, 1.0);
  const double cos_b = std::hypot(R(i, i), R(i, j));
  const double b = std::atan2(sin_b, cos_b);
  double a, c;
  // The general formula loses about 1e-16 / cos_b radians; the locked one about cos_b.
  if (cos_b > 1e-8) {
    a = std::atan2(-s * R(j, k), R(k, k));
    c = std::atan2(-s * R(i, j), R(i, i));
  } else {
    // R = R_i(a) R_j(+-90) R_k(c) depends on a +- c only: fix c, then R * R_k(c)^T * e_j =
    // R_i(a) * e_j = cos(a) e_j + s * sin(a) e_k.
    c = last_deg ? *last_deg * kRadPerDeg : 0.0;
    const Eigen::Matrix3d Rp = R * AxisRotation(k, c * kDegPerRad).transpose();
    a = std::atan2(s * Rp(k, j), Rp(j, j));
  }
  return Eigen::Vector3d(a, b, c) * kDegPerRad;
}

}  // namespace

Eigen::Vector3d EulerFromMatrix(const Eigen::Matrix3d& R, EulerOrder order) {
  return ExtractEuler(R, order, nullptr);
}

Eigen::Vector3d EulerFromMatrixNear(const Eigen::Matrix3d& R, EulerOrder order,
                                    const Eigen::Vector3d& near_deg) {
  const double near_last = WrapDeg(near_deg[2]);
  const Eigen::Vector3d first = ExtractEuler(R, order, &near_last);
  const Eigen::Vector3d second(first[0] + 180.0, 180.0 - first[1], first[2] + 180.0);
  Eigen::Vector3d best;
  double best_dist = INFINITY;
  for (const Eigen::Vector3d& candidate : {first, second}) {
    Eigen::Vector3d shifted;
    for (int n = 0; n < 3; ++n) shifted[n] = NearestTurn(candidate[n], near_deg[n]);
    const double dist = (shifted - near_deg).squaredNorm();
    if (dist < best_dist) {
      best_dist = dist;
      best = shifted;
    }
  }
  return best;
}

Eigen::Vector3d EulerFromQuat(const Eigen::Quaterniond& q, EulerOrder order) {
  return EulerFromMatrix(q.normalized().toRotationMatrix(), order);
}

Eigen::Vector3d EulerFromQuatNear(const Eigen::Quaterniond& q, EulerOrder order,
                                  const Eigen::Vector3d& near_deg) {
  return EulerFromMatrixNear(q.normalized().toRotationMatrix(), order, near_deg);
}

Eigen::Vector3d AxisAngleFromQuat(const Eigen::Quaterniond& q_in) {
  Eigen::Quaterniond q = q_in.normalized();
  if (q.w() < 0) q.coeffs() = -q.coeffs();
  const double sin_half = q.vec().norm();
  if (sin_half < 1e-12) return 2.0 * q.vec();  // first-order, exact enough near identity
  const double angle = 2.0 * std::atan2(sin_half, q.w());
  return q.vec() * (angle / sin_half);
}

Eigen::Quaterniond QuatFromAxisAngle(const Eigen::Vector3d& v) {
  const double angle = v.norm();
  if (angle < 1e-12) return Eigen::Quaterniond(1.0, 0.5 * v.x(), 0.5 * v.y(), 0.5 * v.z()).normalized();
  return Eigen::Quaterniond(Eigen::AngleAxisd(angle, v / angle));
}

Rot6d Rot6dFromMatrix(const Eigen::Matrix3d& R) {
  Rot6d r6;
  r6 << R.col(0), R.col(1);
  return r6;
}

Eigen::Matrix3d MatrixFromRot6d(const Rot6d& r6) {
  const Eigen::Vector3d a = r6.head<3>(), b = r6.tail<3>();
  const Eigen::Vector3d c0 = a.normalized();
  const Eigen::Vector3d c1 = (b - c0.dot(b) * c0).normalized();
  Eigen::Matrix3d R;
  R << c0, c1, c0.cross(c1);
  return R;
}

double GeodesicDistanceDeg(const Eigen::Quaterniond& a, const Eigen::Quaterniond& b) {
  const Eigen::Quaterniond d = a.normalized().conjugate() * b.normalized();
  return 2.0 * std::atan2(d.vec().norm(), std::abs(d.w())) * kDegPerRad;
}

double GeodesicDistanceDeg(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b) {
  return GeodesicDistanceDeg(Eigen::Quaterniond(a), Eigen::Quaterniond(b));
}

double WrapDeg(double angle_deg) {
  // Most angles need no wrapping: no fmod (a streaming model at 120 fps wraps 4,000
  // differences a frame), and the angle comes back exactly.
  if (angle_deg > -180.0 && angle_deg <= 180.0) return angle_deg;
  double wrapped = std::fmod(angle_deg + 180.0, 360.0);
  if (wrapped <= 0.0) wrapped += 360.0;
  return wrapped - 180.0;
}

void UnwrapDeg(double* values, int count, int stride) {
  for (int n = 1; n < count; ++n) {
    double& v = values[n * stride];
    v = NearestTurn(v, values[(n - 1) * stride]);
  }
}

Eigen::Quaterniond NearestSign(const Eigen::Quaterniond& q, const Eigen::Quaterniond& previous) {
  if (q.coeffs().dot(previous.coeffs()) < 0) return Eigen::Quaterniond(-q.coeffs());
  return q;
}

}  // namespace mocap
