#include "service/clients/cpp/coordinates.h"

#include <cctype>
#include <string>

namespace mocap {

int CoordinateConversion::determinant() const {
  // Sign of the permutation (axis) times the product of the signs.
  int inversions = 0;
  for (int i = 0; i < 3; ++i)
    for (int j = i + 1; j < 3; ++j) inversions += axis[i] > axis[j];
  const int perm_sign = inversions % 2 ? -1 : 1;
  return perm_sign * sign[0] * sign[1] * sign[2];
}

WireVec3 CoordinateConversion::Direction(const WireVec3& v) const {
  const double in[3] = {v.x, v.y, v.z};
  return {sign[0] * in[axis[0]], sign[1] * in[axis[1]], sign[2] * in[axis[2]]};
}

WireVec3 CoordinateConversion::Position(const WireVec3& p) const {
  const WireVec3 d = Direction(p);
  return {scale * d.x, scale * d.y, scale * d.z};
}

WireQuat CoordinateConversion::Rotation(const WireQuat& q) const {
  const WireVec3 v = Direction({q.x, q.y, q.z});
  const double det = determinant();
  return {det * v.x, det * v.y, det * v.z, q.w};
}

CoordinateConversion ConversionTo(CoordinateTarget target) {
  CoordinateConversion c;
  switch (target) {
    case CoordinateTarget::kWire:
      break;
    case CoordinateTarget::kUnity:
      c.sign = {-1, 1, 1};
      break;
    case CoordinateTarget::kUnreal:
      c.axis = {2, 0, 1};
      c.sign = {1, -1, 1};
      c.scale = 100.0;
      break;
    case CoordinateTarget::kBlender:
      c.axis = {0, 2, 1};
      c.sign = {1, -1, 1};
      break;
  }
  return c;
}

bool ParseCoordinateTarget(std::string_view name, CoordinateTarget* target) {
  std::string lower;
  for (char ch : name)
    lower.push_back(static_cast<char>(std::tolower(static_cast<unsigned char>(ch))));
  if (lower == "wire")
    *target = CoordinateTarget::kWire;
  else if (lower == "unity")
    *target = CoordinateTarget::kUnity;
  else if (lower == "unreal")
    *target = CoordinateTarget::kUnreal;
  else if (lower == "blender")
    *target = CoordinateTarget::kBlender;
  else
    return false;
  return true;
}

}  // namespace mocap
