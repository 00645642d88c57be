// Conversions from mocapd's wire frame to the frames of common engines and tools.
//
// Wire frame: right-handed, Y up, metres; a subject at rest faces +Z, so +X is the subject's
// left. Every conversion is a change of basis x_in_target = scale * P * x_in_wire with P a
// signed permutation. Positions (root translations, rest offsets, local translations) take
// P and the scale; rotations take R_target = P * R_wire * P^T, applied to EVERY joint's local
// rotation alike (the whole skeleton is re-expressed in the new basis, so FK in the target
// gives the converted world positions). For a quaternion (x, y, z, w) that is
// w' = w, v' = det(P) * P * v: the vector part flips when the handedness changes.
//
//   target   handedness  up   forward (subject faces)  unit   P (rows)
//   Unity    left        +Y   +Z                       m      x' = -x, y' = y, z' = z
//   Unreal   left        +Z   +X                       cm     x' = z, y' = -x, z' = y
//   Blender  right       +Z   -Y                       m      x' = x, y' = -z, z' = y
#pragma once

#include <array>
#include <string_view>

namespace mocap {

enum class CoordinateTarget { kWire, kUnity, kUnreal, kBlender };

struct WireVec3 {
  double x = 0, y = 0, z = 0;
};
struct WireQuat {
  double x = 0, y = 0, z = 0, w = 1;
};

struct CoordinateConversion {
  // P as rows of a signed permutation: row i has the single entry sign[i] in column axis[i].
  std::array<int, 3> axis = {0, 1, 2};
  std::array<int, 3> sign = {1, 1, 1};
  double scale = 1.0;  // target units per metre

  int determinant() const;
  WireVec3 Position(const WireVec3& p) const;   // scaled
  WireVec3 Direction(const WireVec3& v) const;  // not scaled
  WireQuat Rotation(const WireQuat& q) const;
};

CoordinateConversion ConversionTo(CoordinateTarget target);
// "wire", "unity", "unreal", "blender" (case-insensitive); false when unknown.
bool ParseCoordinateTarget(std::string_view name, CoordinateTarget* target);

}  // namespace mocap
