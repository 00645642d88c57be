#include "service/clients/cpp/coordinates.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <random>

namespace mocap {
namespace {

Eigen::Matrix3d Basis(const CoordinateConversion& c) {
  Eigen::Matrix3d p = Eigen::Matrix3d::Zero();
  for (int i = 0; i < 3; ++i) p(i, c.axis[i]) = c.sign[i];
  return p;
}

TEST(CoordinateConversion, EngineConventions) {
  // A point 1 m up, 2 m in front of a subject at rest (who faces +Z), 0.5 m to its left (+X).
  const WireVec3 p{0.5, 1.0, 2.0};
  const WireVec3 unity = ConversionTo(CoordinateTarget::kUnity).Position(p);
  EXPECT_DOUBLE_EQ(unity.y, 1.0);   // Y up
  EXPECT_DOUBLE_EQ(unity.z, 2.0);   // forward +Z
  EXPECT_DOUBLE_EQ(unity.x, -0.5);  // left is -X in Unity
  const WireVec3 unreal = ConversionTo(CoordinateTarget::kUnreal).Position(p);
  EXPECT_DOUBLE_EQ(unreal.z, 100.0);  // Z up, centimetres
  EXPECT_DOUBLE_EQ(unreal.x, 200.0);  // forward +X
  EXPECT_DOUBLE_EQ(unreal.y, -50.0);  // right is +Y, left -Y
  const WireVec3 blender = ConversionTo(CoordinateTarget::kBlender).Position(p);
  EXPECT_DOUBLE_EQ(blender.z, 1.0);   // Z up
  EXPECT_DOUBLE_EQ(blender.y, -2.0);  // the subject faces -Y
  EXPECT_DOUBLE_EQ(blender.x, 0.5);
  EXPECT_EQ(ConversionTo(CoordinateTarget::kUnity).determinant(), -1);
  EXPECT_EQ(ConversionTo(CoordinateTarget::kUnreal).determinant(), -1);
  EXPECT_EQ(ConversionTo(CoordinateTarget::kBlender).determinant(), 1);
}

// The converted rotation must act on converted vectors as the original acts on the originals:
// R_t * (P v) == P * (R v), for every target and random rotations.
TEST(CoordinateConversion, RotationsCommuteWithTheBasisChange) {
  std::mt19937 rng(7);
  std::normal_distribution<double> normal;
  for (CoordinateTarget target : {CoordinateTarget::kWire, CoordinateTarget::kUnity,
                                  CoordinateTarget::kUnreal, CoordinateTarget::kBlender}) {
    const CoordinateConversion c = ConversionTo(target);
    const Eigen::Matrix3d p = Basis(c);
    for (int i = 0; i < 50; ++i) {
      Eigen::Quaterniond q(normal(rng), normal(rng), normal(rng), normal(rng));
      q.normalize();
      const WireQuat wq = c.Rotation({q.x(), q.y(), q.z(), q.w()});
      const Eigen::Quaterniond qt(wq.w, wq.x, wq.y, wq.z);
      EXPECT_NEAR(qt.norm(), 1.0, 1e-12);
      const Eigen::Vector3d v(normal(rng), normal(rng), normal(rng));
      const WireVec3 pv = c.Direction({v.x(), v.y(), v.z()});
      const Eigen::Vector3d lhs = qt * Eigen::Vector3d(pv.x, pv.y, pv.z);
      const Eigen::Vector3d rhs = p * (q * v);
      EXPECT_LT((lhs - rhs).norm(), 1e-9) << "target " << static_cast<int>(target);
    }
  }
}

TEST(CoordinateConversion, ParsesTargetNames) {
  CoordinateTarget t;
  EXPECT_TRUE(ParseCoordinateTarget("Unity", &t));
  EXPECT_EQ(t, CoordinateTarget::kUnity);
  EXPECT_TRUE(ParseCoordinateTarget("unreal", &t));
  EXPECT_EQ(t, CoordinateTarget::kUnreal);
  EXPECT_TRUE(ParseCoordinateTarget("BLENDER", &t));
  EXPECT_EQ(t, CoordinateTarget::kBlender);
  EXPECT_FALSE(ParseCoordinateTarget("maya", &t));
}

}  // namespace
}  // namespace mocap
