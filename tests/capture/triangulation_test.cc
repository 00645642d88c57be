#include "capture/triangulation.h"

#include <gtest/gtest.h>

#include <Eigen/SVD>
#include <random>

#include "ik/input_error.h"
#include "tests/capture/test_util.h"

namespace mocap {
namespace {

using test::Pose;
using test::Project;

// Two cameras 20 cm apart, 3 m in front of (0, 1, 0) and looking at it along +Z (a stereo
// bar): the depth of a point rests on a disparity of about 67 px.
Rig NarrowBaselineRig() {
  Rig rig;
  for (double x : {-0.1, 0.1}) {
    Camera c;
    c.name = x < 0 ? "left" : "right";
    c.width = 1920;
    c.height = 1080;
    c.fx = c.fy = 1000.0;
    c.cx = 959.5;
    c.cy = 539.5;
    c.translation_m = -Eigen::Vector3d(x, 1.0, -3.0);  // R = I: t = -centre
    rig.cameras.push_back(c);
  }
  return rig;
}

// `clean` with 1 px of Gaussian noise on each axis of every keypoint.
FrameSet WithPixelNoise(const FrameSet& clean, std::mt19937_64* rng) {
  std::normal_distribution<double> noise(0.0, 1.0);
  FrameSet noisy = clean;
  for (CameraFrame2D& v : noisy.views) {
    for (Keypoint2D& kp : v.keypoints) {
      kp.x += static_cast<float>(noise(*rng));
      kp.y += static_cast<float>(noise(*rng));
    }
  }
  return noisy;
}

// Keypoints travel as float pixels (rounding up to ~6e-5 px at x = 1900): far below the
// 0.1 mm asked for here.
TEST(Triangulator, ExactProjectionsTriangulateBackWithinATenthOfAMillimetre) {
  const Rig rig = test::TestRing(8, 4.5);
  Triangulator t(rig, Halpe26());
  for (const Eigen::Vector3d& centre :
       {Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(1.2, 0, -0.8), Eigen::Vector3d(-2.0, 0, 1.5)}) {
    const std::vector<Eigen::Vector3d> truth = Pose(centre);
    const FrameSet set = Project(rig, {truth});
    KeypointFrame3D out;
    t.Triangulate(set, &out);
    ASSERT_EQ(out.num_valid(), 26);
    for (int k = 0; k < 26; ++k) {
      EXPECT_LT((out.keypoints[k].position_m - truth[k]).norm(), 1e-4) << k;
      EXPECT_EQ(out.keypoints[k].num_views, 8);
      EXPECT_EQ(out.keypoints[k].view_mask, 0xFFu);
      EXPECT_LT(out.keypoints[k].reprojection_error_px, 1e-3);
      EXPECT_FLOAT_EQ(out.keypoints[k].confidence, 1.0f);
    }
  }
  EXPECT_EQ(t.stats().views_rejected, 0u);
}

// First-order error propagation of the DLT. With rows x*P3 - P1, y*P3 - P2 the algebraic
// residual of view v is d_v * (x_v - pi_v(X)), d_v the depth: the DLT is, to first order, the
// least-squares fit with weights d_v^2 in the normalised image plane. With J_v = d pi_v / dX
// and the pixel noise mapped into the normalised plane (N_v = (d pixel / d normalised)^-1),
// delta = H^-1 sum d_v^2 J_v^T N_v e_v, H = sum d_v^2 J_v^T J_v, so
// Cov = sigma^2 H^-1 (sum d_v^4 J_v^T N_v N_v^T J_v) H^-1.
double ExpectedDltRmsError(const Rig& rig, const Eigen::Vector3d& X, double sigma_px) {
  Eigen::Matrix3d H = Eigen::Matrix3d::Zero(), S = Eigen::Matrix3d::Zero();
  for (const Camera& cam : rig.cameras) {
    const Eigen::Matrix3d R = cam.Rotation();
    const Eigen::Vector3d q = R * X + cam.translation_m;
    const double d = q.z();
    Eigen::Matrix<double, 2, 3> dpi_dq;
    dpi_dq << 1 / q.z(), 0, -q.x() / (q.z() * q.z()), 0, 1 / q.z(), -q.y() / (q.z() * q.z());
    const Eigen::Matrix<double, 2, 3> J = dpi_dq * R;
    // d pixel / d normalised, numerically, through the camera's own projection.
    Camera at_origin = cam;
    at_origin.rotation_rodrigues.setZero();
    at_origin.translation_m.setZero();
    const Eigen::Vector2d n = q.head<2>() / q.z();
    Eigen::Matrix2d D;
    const double h = 1e-6;
    for (int a = 0; a < 2; ++a) {
      Eigen::Vector2d plus = n, minus = n;
      plus[a] += h;
      minus[a] -= h;
      D.col(a) = (ProjectPoint(at_origin, Eigen::Vector3d(plus.x(), plus.y(), 1)) -
                  ProjectPoint(at_origin, Eigen::Vector3d(minus.x(), minus.y(), 1))) /
                 (2 * h);
    }
    const Eigen::Matrix2d N = D.inverse();
    H += d * d * J.transpose() * J;
    S += std::pow(d, 4) * J.transpose() * N * N.transpose() * J;
  }
  const Eigen::Matrix3d Hi = H.inverse();
  return sigma_px * std::sqrt((Hi * S * Hi).trace());
}

TEST(Triangulator, OnePixelNoiseGivesTheExpectedDltError) {
  const Rig rig = test::TestRing(8, 4.5);
  Triangulator t(rig, Halpe26());
  // Off-centre, so depths (and DLT weights) differ between cameras.
  const Eigen::Vector3d X(1.5, 1.0, 0.6);
  const double expected = ExpectedDltRmsError(rig, X, 1.0);
  std::vector<Eigen::Vector3d> truth(26, X);
  FrameSet clean = Project(rig, {truth});
  std::mt19937_64 rng(7);
  double sum2 = 0.0;
  const int trials = 200;  // 26 keypoints each: 5200 samples
  KeypointFrame3D out;
  for (int i = 0; i < trials; ++i) {
    t.Triangulate(WithPixelNoise(clean, &rng), &out);
    for (const Keypoint3D& k : out.keypoints) {
      ASSERT_TRUE(k.valid());
      sum2 += (k.position_m - X).squaredNorm();
    }
  }
  const double rms = std::sqrt(sum2 / (trials * 26));
  // Expected ~2 mm for this geometry; the Monte-Carlo RMS has ~1% standard error.
  EXPECT_GT(expected, 5e-4);
  EXPECT_LT(expected, 5e-3);
  EXPECT_NEAR(rms / expected, 1.0, 0.05) << "rms " << rms << " expected " << expected;
  EXPECT_EQ(t.stats().views_rejected, 0u);
}

TEST(Triangulator, ANarrowBaselineGivesTheExpectedDepthError) {
  const Rig rig = NarrowBaselineRig();
  Triangulator t(rig, Halpe26());
  const Eigen::Vector3d X(0.2, 1.1, 0.1);
  const double expected = ExpectedDltRmsError(rig, X, 1.0);
  std::vector<Eigen::Vector3d> truth(26, X);
  const FrameSet clean = Project(rig, {truth});
  std::mt19937_64 rng(11);
  double sum2 = 0.0, depth2 = 0.0;
  const int trials = 200;
  KeypointFrame3D out;
  for (int i = 0; i < trials; ++i) {
    t.Triangulate(WithPixelNoise(clean, &rng), &out);
    for (const Keypoint3D& k : out.keypoints) {
      ASSERT_TRUE(k.valid());
      ASSERT_EQ(k.num_views, 2);
      sum2 += (k.position_m - X).squaredNorm();
      depth2 += (k.position_m.z() - X.z()) * (k.position_m.z() - X.z());
    }
  }
  const double rms = std::sqrt(sum2 / (trials * 26));
  // About z^2 / (baseline * f) = 3.1^2 / (0.2 * 1000) = 4.8 cm per pixel, nearly all of it in
  // depth: an order of magnitude above the 8-camera ring's.
  EXPECT_GT(expected, 0.03);
  EXPECT_LT(expected, 0.07);
  EXPECT_NEAR(rms / expected, 1.0, 0.05) << "rms " << rms << " expected " << expected;
  EXPECT_GT(depth2 / sum2, 0.95);
}

TEST(Triangulator, AWrongPersonViewIsRejectedPerKeypoint) {
  const Rig rig = test::TestRing(8, 4.5);
  Triangulator t(rig, Halpe26());
  const std::vector<Eigen::Vector3d> subject = Pose(Eigen::Vector3d(0, 0, 0));
  const std::vector<Eigen::Vector3d> other = Pose(Eigen::Vector3d(1.5, 0, 0.3));
  FrameSet set = Project(rig, {subject});
  const FrameSet distractor = Project(rig, {other});
  // In cameras 2 and 5 the left arm is the other person's.
  const std::vector<int> arm = {Halpe26().Find("left_shoulder"), Halpe26().Find("left_elbow"),
                                Halpe26().Find("left_wrist")};
  for (int c : {2, 5}) {
    for (int k : arm) set.views[c].person(0)[k] = distractor.views[c].person(0)[k];
  }
  KeypointFrame3D out;
  t.Triangulate(set, &out);
  for (int k = 0; k < 26; ++k) {
    const Keypoint3D& p = out.keypoints[k];
    ASSERT_TRUE(p.valid()) << k;
    EXPECT_LT((p.position_m - subject[k]).norm(), 1e-4) << k;
    const bool spiked = std::find(arm.begin(), arm.end(), k) != arm.end();
    EXPECT_EQ(p.num_views, spiked ? 6 : 8) << k;
    EXPECT_EQ(p.view_mask, spiked ? 0xFFu & ~(1u << 2) & ~(1u << 5) : 0xFFu) << k;
  }
  EXPECT_EQ(t.stats().views_rejected, 6u);
  // Only the spiked keypoints lose views: the other keypoints of cameras 2 and 5 are kept.
}

TEST(Triangulator, LowConfidenceViewsAreIgnoredAndTwoViewsAreTheMinimum) {
  const Rig rig = test::TestRing(8, 4.5);
  Triangulator t(rig, Halpe26());
  const std::vector<Eigen::Vector3d> subject = Pose(Eigen::Vector3d(0.3, 0, 0.2));
  FrameSet set = Project(rig, {subject});
  for (int c : {0, 1, 2}) set.views[c].person(0)[4].confidence = 0.1f;       // under 0.3
  for (int c = 1; c < 8; ++c) set.views[c].person(0)[7].confidence = 0.0f;   // seen once
  for (int c = 2; c < 8; ++c) set.views[c].person(0)[9] = Keypoint2D{};      // seen twice
  for (int c = 0; c < 8; ++c) set.views[c].person(0)[11].confidence = 0.5f;  // half as sure
  KeypointFrame3D out;
  t.Triangulate(set, &out);
  EXPECT_EQ(out.keypoints[4].num_views, 5);
  EXPECT_EQ(out.keypoints[4].view_mask & 0x7u, 0u);
  EXPECT_FALSE(out.keypoints[7].valid());
  EXPECT_EQ(out.keypoints[7].confidence, 0.0f);
  ASSERT_TRUE(out.keypoints[9].valid());
  EXPECT_EQ(out.keypoints[9].num_views, 2);
  EXPECT_FLOAT_EQ(out.keypoints[9].confidence, 0.5f);  // two views count half
  EXPECT_FLOAT_EQ(out.keypoints[11].confidence, 0.5f);
  EXPECT_EQ(t.stats().keypoints_unseen, 1u);
}

TEST(Triangulator, MissingCamerasAreSkipped) {
  const Rig rig = test::TestRing(8, 4.5);
  Triangulator t(rig, Halpe26());
  const std::vector<Eigen::Vector3d> subject = Pose(Eigen::Vector3d(0, 0, 0));
  FrameSet set = Project(rig, {subject});
  set.present[3] = 0;
  set.views[3].Resize(&Halpe26(), 0);  // stale data would do too: absent views are not read
  set.present[6] = 0;
  set.num_present = 6;
  KeypointFrame3D out;
  t.Triangulate(set, &out);
  for (const Keypoint3D& k : out.keypoints) {
    EXPECT_EQ(k.num_views, 6);
    EXPECT_EQ(k.view_mask & ((1u << 3) | (1u << 6)), 0u);
  }
}

class TriangulatorPeopleTest : public ::testing::Test {
 protected:
  Rig rig_ = test::TestRing(8, 4.5);
  std::vector<Eigen::Vector3d> subject_ = Pose(Eigen::Vector3d(0.1, 0, -0.1));
  std::vector<Eigen::Vector3d> other_ = Pose(Eigen::Vector3d(1.6, 0, 0.4));

  // Both people in every view, in an order that changes from view to view; `subject_index`
  // gets where the subject went.
  FrameSet BothPeople(std::vector<int>* subject_index, const std::vector<int>& single_views = {}) {
    FrameSet set = Project(rig_, {subject_, other_});
    subject_index->assign(8, 0);
    for (int c = 0; c < 8; ++c) {
      CameraFrame2D& v = set.views[c];
      if (std::find(single_views.begin(), single_views.end(), c) != single_views.end()) {
        v.Resize(&Halpe26(), 1);  // keeps person 0, the subject
        continue;
      }
      if (c % 3 == 1) {
        for (int k = 0; k < 26; ++k) std::swap(v.person(0)[k], v.person(1)[k]);
        (*subject_index)[c] = 1;
      }
    }
    return set;
  }

  void ExpectSubject(const KeypointFrame3D& out, const std::vector<int>& subject_index) {
    EXPECT_EQ(out.person_per_view, subject_index);
    ASSERT_EQ(out.num_valid(), 26);
    for (int k = 0; k < 26; ++k)
      EXPECT_LT((out.keypoints[k].position_m - subject_[k]).norm(), 1e-4);
  }
};

TEST_F(TriangulatorPeopleTest, PicksTheSubjectNearestTheRigCentreWithoutHistory) {
  Triangulator t(rig_, Halpe26());
  std::vector<int> index;
  KeypointFrame3D out;
  t.Triangulate(BothPeople(&index), &out);
  ExpectSubject(out, index);
  EXPECT_EQ(t.stats().person_by_hypothesis, 1u);
}

TEST_F(TriangulatorPeopleTest, UsesTheSinglePersonViewsWhenThereAreTwo) {
  Triangulator t(rig_, Halpe26());
  // The other person stands nearer the centre this time: only the views that see one
  // person (the subject) can tell.
  std::swap(subject_, other_);
  std::vector<int> index;
  KeypointFrame3D out;
  t.Triangulate(BothPeople(&index, {0, 4}), &out);
  ExpectSubject(out, index);
  EXPECT_EQ(t.stats().person_by_single_views, 1u);
}

TEST_F(TriangulatorPeopleTest, FollowsThePreviousPose) {
  Triangulator t(rig_, Halpe26());
  KeypointFrame3D out;
  // First frame: the subject alone (away from the centre), then both, the other person nearer
  // the centre: the previous pose keeps the subject.
  subject_ = Pose(Eigen::Vector3d(1.4, 0, 0.2));
  other_ = Pose(Eigen::Vector3d(0.0, 0, 0.0));
  t.Triangulate(Project(rig_, {subject_}), &out);
  for (Eigen::Vector3d& p : subject_) p += Eigen::Vector3d(0.03, 0, 0.01);  // it moved a little
  std::vector<int> index;
  t.Triangulate(BothPeople(&index), &out);
  ExpectSubject(out, index);
  EXPECT_EQ(t.stats().person_by_previous_pose, 1u);
  // After a reset there is no history: the hypothesis picks the person nearer the centre.
  t.Reset();
  t.Triangulate(BothPeople(&index), &out);
  for (int c = 0; c < 8; ++c) EXPECT_EQ(out.person_per_view[c], 1 - index[c]);
}

TEST(SolveDltNormal, MatchesTheSvdOfTheStackedRows) {
  std::mt19937_64 rng(3);
  std::normal_distribution<double> n(0.0, 1.0);
  const Rig rig = test::TestRing(8, 4.5);
  for (int trial = 0; trial < 200; ++trial) {
    const Eigen::Vector3d X(n(rng), 1.0 + 0.5 * n(rng), n(rng));
    const int views = 2 + trial % 7;
    Eigen::MatrixXd A(2 * views, 4);
    for (int v = 0; v < views; ++v) {
      const Camera& c = rig.cameras[(trial + 3 * v) % 8];
      Eigen::Matrix<double, 3, 4> P;
      P << c.Rotation(), c.translation_m;
      const Eigen::Vector3d q = P.leftCols<3>() * X + P.col(3);
      // Noisy normalised observations (about 2 px), so the smallest singular value is not 0.
      const Eigen::Vector2d x = q.head<2>() / q.z() + 0.002 * Eigen::Vector2d(n(rng), n(rng));
      const double w = 0.3 + 0.7 * std::abs(n(rng));
      A.row(2 * v) = w * (x.x() * P.row(2) - P.row(0));
      A.row(2 * v + 1) = w * (x.y() * P.row(2) - P.row(1));
    }
    const Eigen::JacobiSVD<Eigen::MatrixXd> svd(A, Eigen::ComputeFullV);
    const Eigen::Vector4d v = svd.matrixV().col(3);
    const Eigen::Vector3d expected = v.head<3>() / v[3];
    Eigen::Vector3d got;
    ASSERT_TRUE(SolveDltNormal(A.transpose() * A, &got));
    EXPECT_LT((got - expected).norm(), 1e-9) << "trial " << trial;
  }
  // Exact data (smallest singular value 0) too.
  Eigen::Matrix4d exact = Eigen::Matrix4d::Zero();
  const Eigen::Vector3d X(0.3, 1.2, -0.4);
  for (const Camera& c : rig.cameras) {
    Eigen::Matrix<double, 3, 4> P;
    P << c.Rotation(), c.translation_m;
    const Eigen::Vector3d q = P.leftCols<3>() * X + P.col(3);
    const Eigen::Matrix<double, 1, 4> r1 = q.x() / q.z() * P.row(2) - P.row(0);
    const Eigen::Matrix<double, 1, 4> r2 = q.y() / q.z() * P.row(2) - P.row(1);
    exact += r1.transpose() * r1 + r2.transpose() * r2;
  }
  Eigen::Vector3d got;
  ASSERT_TRUE(SolveDltNormal(exact, &got));
  EXPECT_LT((got - X).norm(), 1e-9);
}

// Two views 20 cm apart and a detector's large error (30 px, about 3 % of the image height):
// the two smallest eigenvalues of the normal matrix come close, the power iteration on the
// adjugate has not converged after its fixed steps, and the eigensolver must take over.
TEST(SolveDltNormal, NarrowBaselineWithLargeNoiseMatchesTheSvd) {
  std::mt19937_64 rng(5);
  std::normal_distribution<double> n(0.0, 1.0);
  const Rig rig = NarrowBaselineRig();
  int checked = 0;
  for (int trial = 0; trial < 500; ++trial) {
    const Eigen::Vector3d X(0.5 * n(rng), 1.0 + 0.5 * n(rng), 0.5 * n(rng));
    Eigen::Matrix<double, 4, 4> A;
    for (int v = 0; v < 2; ++v) {
      const Camera& c = rig.cameras[v];
      Eigen::Matrix<double, 3, 4> P;
      P << c.Rotation(), c.translation_m;
      const Eigen::Vector3d q = P.leftCols<3>() * X + P.col(3);
      const Eigen::Vector2d x = q.head<2>() / q.z() + 0.03 * Eigen::Vector2d(n(rng), n(rng));
      const double w = 0.3 + 0.7 * std::abs(n(rng));
      A.row(2 * v) = w * (x.x() * P.row(2) - P.row(0));
      A.row(2 * v + 1) = w * (x.y() * P.row(2) - P.row(1));
    }
    const Eigen::JacobiSVD<Eigen::Matrix4d> svd(A, Eigen::ComputeFullV);
    const Eigen::Vector4d v = svd.matrixV().col(3);
    if (!(std::abs(v[3]) > 1e-6)) continue;  // a point at infinity: nothing to compare
    const Eigen::Vector3d expected = v.head<3>() / v[3];
    Eigen::Vector3d got;
    ASSERT_TRUE(SolveDltNormal(A.transpose() * A, &got)) << "trial " << trial;
    EXPECT_LT((got - expected).norm(), 1e-5)
        << "trial " << trial << ": " << got.transpose() << " vs " << expected.transpose();
    ++checked;
  }
  EXPECT_GT(checked, 450);
}

TEST(TriangulatorConfig, ChecksItsFields) {
  TriangulatorConfig c;
  EXPECT_NO_THROW(c.Check());
  c.min_views = 1;
  EXPECT_THROW(c.Check(), InputError);
  c = TriangulatorConfig{};
  c.max_reprojection_error_px = 0.0;
  EXPECT_THROW(c.Check(), InputError);
}

}  // namespace
}  // namespace mocap
