// Rotation conventions and conversions.
//
// Euler angles follow BVH: the three rotation channels are listed in some order, say
// "Zrotation Xrotation Yrotation", and compose in that order, R = Rz(a0) * Rx(a1) * Ry(a2),
// applied to column vectors (x_in_parent = R * x_in_joint + offset). Angles in degrees,
// given in listed order. 6D is the first two columns of R (Zhou et al. 2019).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <array>
#include <optional>
#include <string>
#include <string_view>

namespace mocap {

enum class EulerOrder { kXYZ, kXZY, kYXZ, kYZX, kZXY, kZYX };

inline constexpr std::array<EulerOrder, 6> kAllEulerOrders = {
    EulerOrder::kXYZ, EulerOrder::kXZY, EulerOrder::kYXZ,
    EulerOrder::kYZX, EulerOrder::kZXY, EulerOrder::kZYX};

// Axis indices (0 = X, 1 = Y, 2 = Z) in listed order.
std::array<int, 3> EulerAxes(EulerOrder order);
// "XYZ", "ZXY", ...
std::string EulerOrderName(EulerOrder order);
// The order whose listed axes are (a0, a1, a2); empty unless they are a permutation of 0, 1, 2.
std::optional<EulerOrder> EulerOrderFromAxes(int a0, int a1, int a2);
std::optional<EulerOrder> EulerOrderFromName(std::string_view name);

// Rotation about one principal axis (0, 1, 2) by angle_deg.
Eigen::Matrix3d AxisRotation(int axis, double angle_deg);

Eigen::Matrix3d MatrixFromEuler(const Eigen::Vector3d& angles_deg, EulerOrder order);
Eigen::Quaterniond QuatFromEuler(const Eigen::Vector3d& angles_deg, EulerOrder order);

// Angles (listed order) with the middle angle in [-90, 90] and the others in (-180, 180].
// At gimbal lock the last angle is set to 0.
Eigen::Vector3d EulerFromMatrix(const Eigen::Matrix3d& R, EulerOrder order);
// Of all angle triples that give R (both branches, any multiple of 360 per angle), the one
// nearest `near_deg`; this is how a stream of rotations becomes Euler channels without
// 360-degree jumps or branch flips. At gimbal lock the last angle keeps near_deg's value.
Eigen::Vector3d EulerFromMatrixNear(const Eigen::Matrix3d& R, EulerOrder order,
                                    const Eigen::Vector3d& near_deg);
Eigen::Vector3d EulerFromQuat(const Eigen::Quaterniond& q, EulerOrder order);
Eigen::Vector3d EulerFromQuatNear(const Eigen::Quaterniond& q, EulerOrder order,
                                  const Eigen::Vector3d& near_deg);

// Axis-angle vector (axis * angle in radians, angle in [0, pi]).
Eigen::Vector3d AxisAngleFromQuat(const Eigen::Quaterniond& q);
Eigen::Quaterniond QuatFromAxisAngle(const Eigen::Vector3d& axis_angle_rad);

using Rot6d = Eigen::Matrix<double, 6, 1>;
// First column of R, then second column.
Rot6d Rot6dFromMatrix(const Eigen::Matrix3d& R);
// Gram-Schmidt of the two columns; any 6-vector whose halves are not parallel maps to a rotation.
Eigen::Matrix3d MatrixFromRot6d(const Rot6d& r6);

// Angle of the rotation taking a to b, in degrees, in [0, 180].
double GeodesicDistanceDeg(const Eigen::Quaterniond& a, const Eigen::Quaterniond& b);
double GeodesicDistanceDeg(const Eigen::Matrix3d& a, const Eigen::Matrix3d& b);

// Angle wrapped into (-180, 180].
double WrapDeg(double angle_deg);
// `angle` shifted by a whole number of turns to lie nearest `near` (degrees).
double NearestTurn(double angle, double near);
// Removes 360-degree jumps along time in place: values[i * stride], i < count.
void UnwrapDeg(double* values, int count, int stride = 1);

// q or -q, whichever is nearer `previous` (keeps a stream of quaternions sign-continuous).
Eigen::Quaterniond NearestSign(const Eigen::Quaterniond& q, const Eigen::Quaterniond& previous);

}  // namespace mocap
