// Weighted rigid alignment of two point sets (Kabsch / Umeyama without scale).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <optional>

#include "ik/span.h"

namespace mocap {

// b_from_a = [R | t] minimising sum_k w_k |R * a_k + t - b_k|^2 over rotations R (det +1).
struct RigidTransform {
  Eigen::Matrix3d rotation = Eigen::Matrix3d::Identity();
  Eigen::Vector3d translation = Eigen::Vector3d::Zero();

  Eigen::Vector3d operator*(const Eigen::Vector3d& x) const { return rotation * x + translation; }
};

// Points with a non-positive or non-finite weight are ignored. Empty when fewer than three
// points count or when they are (nearly) collinear, so the rotation is not determined:
// the second singular value of the weighted covariance must exceed `min_spread` times the
// first.
std::optional<RigidTransform> FitRigid(Span<const Eigen::Vector3d> a, Span<const Eigen::Vector3d> b,
                                       Span<const double> weights, double min_spread = 1e-3);

// The rotation about the origin that best maps the directions a_k onto b_k (weighted), i.e.
// minimises sum_k w_k |R * a_k - b_k|^2. With a single direction (or parallel ones) it is the
// smallest rotation taking the weighted sum of a onto that of b. Identity when no weight counts.
Eigen::Matrix3d FitRotation(Span<const Eigen::Vector3d> a, Span<const Eigen::Vector3d> b,
                            Span<const double> weights, double min_spread = 1e-2);

}  // namespace mocap
