#include "capture/triangulation.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <bitset>
#include <cmath>
#include <limits>
#include <tuple>

#include "ik/input_error.h"
#include "ik/median.h"

namespace mocap {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr int kMaxCameras = 32;
// Hypotheses whose consistency scores differ by less than this per scored view are equally
// good; the one nearer the rig's centre wins.
constexpr double kHypothesisTiePx = 20.0;

// adj(M) = det(M) M^-1, from the 2x2 minors of rows 0-1 and rows 2-3 (Laplace expansion).
Eigen::Matrix4d Adjugate(const Eigen::Matrix4d& m) {
  const double s0 = m(0, 0) * m(1, 1) - m(1, 0) * m(0, 1);
  const double s1 = m(0, 0) * m(1, 2) - m(1, 0) * m(0, 2);
  const double s2 = m(0, 0) * m(1, 3) - m(1, 0) * m(0, 3);
  const double s3 = m(0, 1) * m(1, 2) - m(1, 1) * m(0, 2);
  const double s4 = m(0, 1) * m(1, 3) - m(1, 1) * m(0, 3);
  const double s5 = m(0, 2) * m(1, 3) - m(1, 2) * m(0, 3);
  const double c5 = m(2, 2) * m(3, 3) - m(3, 2) * m(2, 3);
  const double c4 = m(2, 1) * m(3, 3) - m(3, 1) * m(2, 3);
  const double c3 = m(2, 1) * m(3, 2) - m(3, 1) * m(2, 2);
  const double c2 = m(2, 0) * m(3, 3) - m(3, 0) * m(2, 3);
  const double c1 = m(2, 0) * m(3, 2) - m(3, 0) * m(2, 2);
  const double c0 = m(2, 0) * m(3, 1) - m(3, 0) * m(2, 1);
  Eigen::Matrix4d a;
  a(0, 0) = m(1, 1) * c5 - m(1, 2) * c4 + m(1, 3) * c3;
  a(0, 1) = -m(0, 1) * c5 + m(0, 2) * c4 - m(0, 3) * c3;
  a(0, 2) = m(3, 1) * s5 - m(3, 2) * s4 + m(3, 3) * s3;
  a(0, 3) = -m(2, 1) * s5 + m(2, 2) * s4 - m(2, 3) * s3;
  a(1, 0) = -m(1, 0) * c5 + m(1, 2) * c2 - m(1, 3) * c1;
  a(1, 1) = m(0, 0) * c5 - m(0, 2) * c2 + m(0, 3) * c1;
  a(1, 2) = -m(3, 0) * s5 + m(3, 2) * s2 - m(3, 3) * s1;
  a(1, 3) = m(2, 0) * s5 - m(2, 2) * s2 + m(2, 3) * s1;
  a(2, 0) = m(1, 0) * c4 - m(1, 1) * c2 + m(1, 3) * c0;
  a(2, 1) = -m(0, 0) * c4 + m(0, 1) * c2 - m(0, 3) * c0;
  a(2, 2) = m(3, 0) * s4 - m(3, 1) * s2 + m(3, 3) * s0;
  a(2, 3) = -m(2, 0) * s4 + m(2, 1) * s2 - m(2, 3) * s0;
  a(3, 0) = -m(1, 0) * c3 + m(1, 1) * c1 - m(1, 2) * c0;
  a(3, 1) = m(0, 0) * c3 - m(0, 1) * c1 + m(0, 2) * c0;
  a(3, 2) = -m(3, 0) * s3 + m(3, 1) * s1 - m(3, 2) * s0;
  a(3, 3) = m(2, 0) * s3 - m(2, 1) * s1 + m(2, 2) * s0;
  return a;
}

// SolveDltNormal: normalisations of the adjugate's power iteration (the first on one of its
// columns), and the largest error left in the point (metres) that counts as converged.
constexpr int kPowerSteps = 4;
constexpr double kPowerToleranceM = 1e-6;

int Popcount(uint32_t mask) { return static_cast<int>(std::bitset<32>(mask).count()); }

}  // namespace

bool SolveDltNormal(const Eigen::Matrix4d& normal, Eigen::Vector3d* point) {
  // Power iteration on the adjugate: adj(M) has M's eigenvectors with eigenvalues the products
  // of the other three eigenvalues, so its dominant eigenvector is M's smallest, and each step
  // shrinks the error by the ratio of M's two smallest eigenvalues (tiny for a well-posed
  // point). Unlike M^-1 it exists when the data are exact (M singular).
  const Eigen::Matrix4d adj = Adjugate(normal);
  int start;
  adj.diagonal().maxCoeff(&start);
  Eigen::Vector4d v = adj.col(start), previous = Eigen::Vector4d::Zero();
  double turn = 0.0, previous_turn = 0.0;  // |v_k - v_k-1| of the last two steps
  bool ok = true;
  for (int i = 0; i < kPowerSteps && ok; ++i) {
    const double norm = v.norm();
    ok = norm > 1e-300 && std::isfinite(norm);
    if (!ok) break;
    v /= norm;
    if (i > 0) {
      previous_turn = turn;
      turn = (v - previous).norm();
    }
    previous = v;
    if (i + 1 < kPowerSteps) v = adj * v;
  }
  // Convergence (adj(M) is positive semi-definite: no sign flips): each step turns v by the
  // rate r times the last turn, so the error left is about turn * r / (1 - r), and the point
  // X = v.head(3) / v[3] moves by at most that times (1 + |X|)^2. M's two smallest eigenvalues
  // close together (nearly parallel rays, large noise) make r large: the eigensolver answers.
  if (ok && turn > 1e-15) {
    const double rate = turn / previous_turn;
    const double reach = 1.0 + v.head<3>().norm() / std::abs(v[3]);
    ok = rate < 0.5 && turn * rate / (1.0 - rate) * reach * reach <= kPowerToleranceM;
  }
  if (!ok) {
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix4d> solver(normal);
    v = solver.eigenvectors().col(0);
  }
  if (!(std::abs(v[3]) > 1e-12 * v.head<3>().norm())) return false;
  *point = v.head<3>() / v[3];
  return point->allFinite();
}

void TriangulatorConfig::Check() const {
  const std::string source = "triangulation";
  if (!(min_confidence >= 0.0)) throw InputError(source, "min_confidence: must not be negative");
  if (!(max_reprojection_error_px > 0.0))
    throw InputError(source, "max_reprojection_error_px: must be positive");
  if (min_views < 2) throw InputError(source, "min_views: a point needs at least 2 views");
  if (!(person_max_distance_px > 0.0))
    throw InputError(source, "person_max_distance_px: must be positive");
  if (!(max_keypoint_jump_m > 0.0))
    throw InputError(source, "max_keypoint_jump_m: must be positive");
  if (!(undistort_tolerance_px > 0.0))
    throw InputError(source, "undistort_tolerance_px: must be positive");
  if (previous_pose_max_age < 0)
    throw InputError(source, "previous_pose_max_age: must not be negative");
}

Triangulator::Triangulator(const Rig& rig, const KeypointLayout& layout,
                           const TriangulatorConfig& config)
    : rig_(rig), layout_(layout), config_(config) {
  config_.Check();
  MOCAP_CHECK(rig.size() >= 1 && rig.size() <= kMaxCameras);
  const int n = rig.size();
  views_.resize(n);
  // The rig's centre: the point nearest every optical axis (least squares).
  Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
  Eigen::Vector3d b = Eigen::Vector3d::Zero();
  Eigen::Vector3d mean_centre = Eigen::Vector3d::Zero();
  for (int c = 0; c < n; ++c) {
    const Camera& cam = rig.cameras[c];
    const Eigen::Matrix3d R = cam.Rotation();
    views_[c].P.leftCols<3>() = R;
    views_[c].P.col(3) = cam.translation_m;
    views_[c].focal_px = cam.focal_px();
    views_[c].undistort_iterations = UndistortIterationsFor(cam, config_.undistort_tolerance_px);
    const Eigen::Vector3d centre = cam.Centre();
    const Eigen::Vector3d axis = R.row(2).transpose();
    const Eigen::Matrix3d reject = Eigen::Matrix3d::Identity() - axis * axis.transpose();
    A += reject;
    b += reject * centre;
    mean_centre += centre / n;
  }
  const Eigen::FullPivLU<Eigen::Matrix3d> lu(A);
  rig_centre_ = lu.rank() == 3 ? Eigen::Vector3d(lu.solve(b)) : mean_centre;

  pixels_.resize(n);
  normalized_.resize(n);
  person_.assign(n, -1);
  hypothesis_person_.assign(n, -1);
  slot_camera_.resize(n);
  slot_normal_.resize(n);
  slot_observed_.resize(n);
  slot_error2_.resize(n);
  scratch_.reserve(layout.size());
  for (KeypointFrame3D* f : {&reference_, &hypothesis_, &previous_}) {
    f->layout = &layout_;
    f->keypoints.resize(layout.size());
    f->person_per_view.assign(n, -1);
  }
}

void Triangulator::Reset() { previous_age_ = -1; }

void Triangulator::Undistort(const FrameSet& set) {
  const int K = layout_.size();
  for (int c = 0; c < rig_.size(); ++c) {
    if (!set.present[c]) continue;
    const CameraFrame2D& view = set.views[c];
    MOCAP_CHECK(view.num_people == 0 || view.layout == &layout_);
    const size_t count = static_cast<size_t>(view.num_people) * K;
    if (count == 0) continue;
    pixels_[c].resize(count);
    normalized_[c].resize(count);
    for (size_t i = 0; i < count; ++i) {
      pixels_[c][i] = Eigen::Vector2d(view.keypoints[i].x, view.keypoints[i].y);
    }
    UndistortPoints(rig_.cameras[c], pixels_[c], normalized_[c], views_[c].undistort_iterations);
  }
}

int Triangulator::CollectSlots(int k, const FrameSet& set, const std::vector<int>& person,
                               Eigen::Matrix4d* sum) {
  const int K = layout_.size();
  *sum = Eigen::Matrix4d::Zero();
  int n = 0;
  for (int c = 0; c < rig_.size(); ++c) {
    const int p = person[c];
    if (p < 0) continue;
    const Keypoint2D& kp = set.views[c].keypoints[static_cast<size_t>(p) * K + k];
    if (!kp.detected() || kp.confidence < config_.min_confidence) continue;
    const Eigen::Vector2d& x = normalized_[c][static_cast<size_t>(p) * K + k];
    const Eigen::Matrix<double, 3, 4>& P = views_[c].P;
    const Eigen::Matrix<double, 1, 4> r1 = x.x() * P.row(2) - P.row(0);
    const Eigen::Matrix<double, 1, 4> r2 = x.y() * P.row(2) - P.row(1);
    const double w = config_.weight_by_confidence ? kp.confidence : 1.0;
    slot_normal_[n].noalias() = (w * w) * (r1.transpose() * r1 + r2.transpose() * r2);
    *sum += slot_normal_[n];
    slot_camera_[n] = c;
    slot_observed_[n] = x;
    ++n;
  }
  num_slots_ = n;
  return n;
}

Triangulator::Fit Triangulator::FitPoint(const Eigen::Vector3d& X, SlotMask mask) {
  const double max_error2 = config_.max_reprojection_error_px * config_.max_reprojection_error_px;
  Fit fit;
  for (int i = 0; i < num_slots_; ++i) {
    const View& v = views_[slot_camera_[i]];
    const Eigen::Vector3d q = v.P.leftCols<3>() * X + v.P.col(3);
    const double e2 = q.z() > 1e-9 ? (q.head<2>() / q.z() - slot_observed_[i]).squaredNorm() *
                                         v.focal_px * v.focal_px
                                   : kInf;
    slot_error2_[i] = e2;
    if (!(mask & (1u << i))) continue;
    fit.worst_error2 = std::max(fit.worst_error2, e2);
    if (e2 <= max_error2) {
      ++fit.count;
      fit.fit_error2 += e2;
      fit.fits |= 1u << i;
    }
  }
  return fit;
}

bool Triangulator::SolveSlots(SlotMask mask, Eigen::Vector3d* X) const {
  Eigen::Matrix4d m = Eigen::Matrix4d::Zero();
  for (int i = 0; i < num_slots_; ++i) {
    if (mask & (1u << i)) m += slot_normal_[i];
  }
  return SolveDltNormal(m, X);
}

bool Triangulator::NearPrior(const Eigen::Vector3d& X, const Keypoint3D* prior) const {
  return !prior || (X - prior->position_m).norm() <= config_.max_keypoint_jump_m;
}

Triangulator::SlotMask Triangulator::AllSlotsIfTheyFit(const Eigen::Matrix4d& sum) {
  const SlotMask all = num_slots_ == 32 ? 0xFFFFFFFFu : (1u << num_slots_) - 1;
  const double max_error2 = config_.max_reprojection_error_px * config_.max_reprojection_error_px;
  Eigen::Vector3d X;
  if (!SolveDltNormal(sum, &X)) return 0;
  return FitPoint(X, all).worst_error2 <= max_error2 ? all : 0;
}

Triangulator::SlotMask Triangulator::LeaveOneSlotOut(const Eigen::Matrix4d& sum,
                                                     const Keypoint3D* prior) {
  const SlotMask all = num_slots_ == 32 ? 0xFFFFFFFFu : (1u << num_slots_) - 1;
  const double max_error2 = config_.max_reprojection_error_px * config_.max_reprojection_error_px;
  SlotMask chosen = 0;
  double best = kInf;
  bool best_near = false;
  for (int d = 0; d < num_slots_; ++d) {
    Eigen::Vector3d X;
    const SlotMask mask = all & ~(1u << d);
    if (!SolveDltNormal(sum - slot_normal_[d], &X)) continue;
    const Fit fit = FitPoint(X, mask);
    if (fit.worst_error2 > max_error2) continue;
    const bool is_near = NearPrior(X, prior);
    if ((is_near && !best_near) || (is_near == best_near && fit.fit_error2 < best)) {
      best = fit.fit_error2;
      best_near = is_near;
      chosen = mask;
    }
  }
  return chosen;
}

Triangulator::SlotMask Triangulator::SlotsByConsensus(const Keypoint3D* prior) {
  const int n = num_slots_;
  const SlotMask all = n == 32 ? 0xFFFFFFFFu : (1u << n) - 1;
  const double max_error2 = config_.max_reprojection_error_px * config_.max_reprojection_error_px;
  // Every pair of slots is a hypothesis; the one most other slots agree with wins.
  int best_fits = 0;
  bool best_near = false;
  double best_sum = kInf;
  SlotMask best_mask = 0;
  for (int a = 0; a < n; ++a) {
    for (int b = a + 1; b < n; ++b) {
      Eigen::Vector3d X;
      if (!SolveDltNormal(slot_normal_[a] + slot_normal_[b], &X)) continue;
      const Fit fit = FitPoint(X, all);
      if (fit.count < config_.min_views || !(fit.fits & (1u << a)) || !(fit.fits & (1u << b)))
        continue;
      const bool is_near = NearPrior(X, prior);
      if (std::make_tuple(is_near, fit.count, -fit.fit_error2) >
          std::make_tuple(best_near, best_fits, -best_sum)) {
        best_near = is_near;
        best_fits = fit.count;
        best_sum = fit.fit_error2;
        best_mask = fit.fits;
      }
    }
  }
  // Refit on the agreeing slots until they stop changing, then drop any that no longer fit.
  SlotMask mask = best_mask;
  Eigen::Vector3d X;
  for (int round = 0; round < 4 && mask; ++round) {
    if (!SolveSlots(mask, &X)) {
      mask = 0;
      break;
    }
    const Fit fit = FitPoint(X, all);
    if (fit.fits == mask) break;
    if (fit.count < config_.min_views) break;
    mask = fit.fits;
  }
  while (mask && Popcount(mask) >= config_.min_views) {
    if (!SolveSlots(mask, &X)) break;
    if (FitPoint(X, mask).worst_error2 <= max_error2) return mask;
    int drop = -1;
    for (int i = 0; i < n; ++i) {
      if ((mask & (1u << i)) && (drop < 0 || slot_error2_[i] > slot_error2_[drop])) drop = i;
    }
    mask &= ~(1u << drop);
  }
  return 0;
}

void Triangulator::WriteKeypoint(int k, const FrameSet& set, const std::vector<int>& person,
                                 SlotMask chosen, const Eigen::Vector3d& X, Keypoint3D* out) const {
  const int K = layout_.size();
  const int count = Popcount(chosen);
  double error_sum = 0.0, confidence = 0.0;
  for (int i = 0; i < num_slots_; ++i) {
    if (!(chosen & (1u << i))) continue;
    const int c = slot_camera_[i];
    error_sum += std::sqrt(slot_error2_[i]);
    out->view_mask |= 1u << c;
    confidence += set.views[c].keypoints[static_cast<size_t>(person[c]) * K + k].confidence;
  }
  out->position_m = X;
  out->num_views = count;
  out->reprojection_error_px = static_cast<float>(error_sum / count);
  out->confidence = static_cast<float>(confidence / count * std::min(1.0, (count - 1) / 2.0));
}

bool Triangulator::SolveKeypoint(int k, const FrameSet& set, const std::vector<int>& person,
                                 bool count_stats, const Keypoint3D* prior, Keypoint3D* out) {
  *out = Keypoint3D{};
  Eigen::Matrix4d sum;
  const int n = CollectSlots(k, set, person, &sum);
  if (n < config_.min_views) {
    if (count_stats) ++stats_.keypoints_unseen;
    return false;
  }
  // 1. Every view; 2. one bad view: leave each out in turn; 3. consensus of pairs.
  SlotMask chosen = AllSlotsIfTheyFit(sum);
  if (!chosen && n > config_.min_views) chosen = LeaveOneSlotOut(sum, prior);
  if (!chosen && n > config_.min_views) chosen = SlotsByConsensus(prior);
  Eigen::Vector3d X;
  if (!chosen || !SolveSlots(chosen, &X)) {
    if (count_stats) ++stats_.keypoints_failed;
    return false;
  }
  FitPoint(X, chosen);
  WriteKeypoint(k, set, person, chosen, X, out);
  if (count_stats) {
    ++stats_.keypoints_triangulated;
    stats_.views_rejected += n - Popcount(chosen);
  }
  return true;
}

void Triangulator::TriangulateAll(const FrameSet& set, const std::vector<int>& person,
                                  bool count_stats, const KeypointFrame3D* prior_pose,
                                  KeypointFrame3D* out) {
  out->layout = &layout_;
  out->frame_number = set.frame_number;
  out->capture_time_ns = set.capture_time_ns;
  out->keypoints.resize(layout_.size());
  out->person_per_view = person;
  for (int k = 0; k < layout_.size(); ++k) {
    const Keypoint3D* prior = prior_pose && prior_pose->keypoints[k].valid()
                                  ? &prior_pose->keypoints[k]
                                  : nullptr;
    SolveKeypoint(k, set, person, count_stats, prior, &out->keypoints[k]);
  }
}

void Triangulator::Prepare(const FrameSet& set) {
  MOCAP_CHECK(set.num_cameras() == rig_.size() &&
              static_cast<int>(set.present.size()) == rig_.size());
  Undistort(set);
}

void Triangulator::TriangulatePerson(const FrameSet& set, const std::vector<int>& person,
                                     const KeypointFrame3D* prior, KeypointFrame3D* out) {
  MOCAP_CHECK(static_cast<int>(person.size()) == rig_.size());
  TriangulateAll(set, person, false, prior, out);
}

double Triangulator::PersonDistanceM(const FrameSet& set, int c, int p,
                                     const KeypointFrame3D& pose, int min_keypoints) const {
  return PersonDistance(set, c, p, pose, /*metres=*/true, min_keypoints);
}

double Triangulator::PersonDistance(const FrameSet& set, int c, int p,
                                    const KeypointFrame3D& pose, bool metres,
                                    int min_keypoints) const {
  const int K = layout_.size();
  const View& v = views_[c];
  scratch_.clear();
  for (int k = 0; k < K; ++k) {
    const Keypoint3D& ref = pose.keypoints[k];
    if (!ref.valid()) continue;
    const Keypoint2D& kp = set.views[c].keypoints[static_cast<size_t>(p) * K + k];
    if (!kp.detected() || kp.confidence < config_.min_confidence) continue;
    const Eigen::Vector3d q = v.P.leftCols<3>() * ref.position_m + v.P.col(3);
    if (!(q.z() > 1e-9)) continue;
    const Eigen::Vector2d& x = normalized_[c][static_cast<size_t>(p) * K + k];
    // Normalised-plane distance, scaled to pixels or to metres at the keypoint's depth.
    scratch_.push_back((q.head<2>() / q.z() - x).norm() * (metres ? q.z() : v.focal_px));
  }
  if (static_cast<int>(scratch_.size()) < std::max(1, min_keypoints)) return kInf;
  return MedianInPlace(&scratch_);
}

double Triangulator::RayDistanceM(const FrameSet& set, int a, int p, int b, int q,
                                  int min_keypoints) const {
  const int K = layout_.size();
  // Ray of camera c through normalised point x: centre + s * R^T (x, 1).
  const Eigen::Matrix3d Ra = views_[a].P.leftCols<3>(), Rb = views_[b].P.leftCols<3>();
  const Eigen::Vector3d ca = -Ra.transpose() * views_[a].P.col(3);
  const Eigen::Vector3d cb = -Rb.transpose() * views_[b].P.col(3);
  scratch_.clear();
  for (int k = 0; k < K; ++k) {
    const Keypoint2D& ka = set.views[a].keypoints[static_cast<size_t>(p) * K + k];
    const Keypoint2D& kb = set.views[b].keypoints[static_cast<size_t>(q) * K + k];
    if (!ka.detected() || ka.confidence < config_.min_confidence || !kb.detected() ||
        kb.confidence < config_.min_confidence)
      continue;
    const Eigen::Vector2d& xa = normalized_[a][static_cast<size_t>(p) * K + k];
    const Eigen::Vector2d& xb = normalized_[b][static_cast<size_t>(q) * K + k];
    const Eigen::Vector3d da = (Ra.transpose() * xa.homogeneous()).normalized();
    const Eigen::Vector3d db = (Rb.transpose() * xb.homogeneous()).normalized();
    const Eigen::Vector3d n = da.cross(db);
    const double n_norm = n.norm();
    if (n_norm < 1e-6) continue;
    // Both points must lie in front of their cameras: the closest points' ray parameters
    // (s_a, s_b) from the 2x2 normal equations.
    const Eigen::Vector3d w = cb - ca;
    const double d_ab = da.dot(db);
    const double denom = 1.0 - d_ab * d_ab;
    const double sa = (w.dot(da) - d_ab * w.dot(db)) / denom;
    const double sb = (d_ab * w.dot(da) - w.dot(db)) / denom;
    if (sa <= 0 || sb <= 0) {
      scratch_.push_back(kInf);
      continue;
    }
    scratch_.push_back(std::abs(w.dot(n)) / n_norm);
  }
  if (static_cast<int>(scratch_.size()) < std::max(1, min_keypoints)) return kInf;
  return MedianInPlace(&scratch_);
}

double Triangulator::PersonDistancePx(const FrameSet& set, int c, int p,
                                      const KeypointFrame3D& reference) const {
  return PersonDistance(set, c, p, reference, /*metres=*/false, 3);
}

int Triangulator::NearestPerson(const FrameSet& set, int c, const KeypointFrame3D& reference,
                                double* distance) const {
  int best = -1;
  *distance = kInf;
  for (int p = 0; p < set.views[c].num_people; ++p) {
    const double d = PersonDistancePx(set, c, p, reference);
    if (d < *distance) {
      *distance = d;
      best = p;
    }
  }
  return best;
}

bool Triangulator::ReferenceFromHypotheses(const FrameSet& set) {
  // Seed views: the two with the fewest (but some) people.
  int a = -1, b = -1;
  for (int c = 0; c < rig_.size(); ++c) {
    if (!set.present[c] || set.views[c].num_people == 0) continue;
    const int n = set.views[c].num_people;
    if (a < 0 || n < set.views[a].num_people) {
      b = a;
      a = c;
    } else if (b < 0 || n < set.views[b].num_people) {
      b = c;
    }
  }
  if (a < 0 || b < 0) return false;
  const double cap = 2.0 * config_.person_max_distance_px;
  double best_score = kInf;
  double best_centre = kInf;
  bool found = false;
  for (int i = 0; i < set.views[a].num_people; ++i) {
    for (int j = 0; j < set.views[b].num_people; ++j) {
      std::fill(hypothesis_person_.begin(), hypothesis_person_.end(), -1);
      hypothesis_person_[a] = i;
      hypothesis_person_[b] = j;
      TriangulateAll(set, hypothesis_person_, false, nullptr, &hypothesis_);
      if (hypothesis_.num_valid() < 3) continue;
      double score = 0.0;
      int scored = 0;
      for (int c = 0; c < rig_.size(); ++c) {
        if (c == a || c == b || !set.present[c] || set.views[c].num_people == 0) continue;
        double d;
        NearestPerson(set, c, hypothesis_, &d);
        score += std::min(d, cap);
        ++scored;
      }
      Eigen::Vector3d centroid = Eigen::Vector3d::Zero();
      for (const Keypoint3D& k : hypothesis_.keypoints) {
        if (k.valid()) centroid += k.position_m;
      }
      const double centre = (centroid / hypothesis_.num_valid() - rig_centre_).norm();
      const double tie = kHypothesisTiePx * std::max(scored, 1);
      if (!found || score < best_score - tie ||
          (score <= best_score + tie && centre < best_centre)) {
        best_score = score;
        best_centre = centre;
        reference_ = hypothesis_;
        found = true;
      }
    }
  }
  return found;
}

void Triangulator::ChoosePeople(const FrameSet& set) {
  bool ambiguous = false;
  int single = 0;
  for (int c = 0; c < rig_.size(); ++c) {
    const int n = set.present[c] ? set.views[c].num_people : 0;
    person_[c] = n == 0 ? -1 : (n == 1 ? 0 : -2);
    ambiguous |= n > 1;
    single += n == 1;
  }
  if (!ambiguous) return;

  const KeypointFrame3D* reference = nullptr;
  if (previous_age_ >= 0 && previous_age_ < config_.previous_pose_max_age &&
      previous_.num_valid() >= 3) {
    reference = &previous_;
    ++stats_.person_by_previous_pose;
  }
  if (!reference && single >= 2) {
    for (int c = 0; c < rig_.size(); ++c) hypothesis_person_[c] = person_[c] >= 0 ? person_[c] : -1;
    TriangulateAll(set, hypothesis_person_, false, nullptr, &reference_);
    if (reference_.num_valid() >= 3) {
      reference = &reference_;
      ++stats_.person_by_single_views;
    }
  }
  if (!reference && ReferenceFromHypotheses(set)) {
    reference = &reference_;
    ++stats_.person_by_hypothesis;
  }
  for (int c = 0; c < rig_.size(); ++c) {
    if (person_[c] != -2) continue;
    double distance = kInf;
    const int p = reference ? NearestPerson(set, c, *reference, &distance) : -1;
    if (p >= 0 && distance <= config_.person_max_distance_px) {
      person_[c] = p;
    } else {
      person_[c] = -1;
      ++stats_.views_without_subject;
    }
  }
}

void Triangulator::Triangulate(const FrameSet& set, KeypointFrame3D* out) {
  MOCAP_CHECK(set.num_cameras() == rig_.size() &&
              static_cast<int>(set.present.size()) == rig_.size());
  Undistort(set);
  ChoosePeople(set);
  TriangulateAll(set, person_, true, previous_age_ == 0 ? &previous_ : nullptr, out);
  ++stats_.frames;
  if (out->num_valid() >= 3) {
    previous_ = *out;
    previous_age_ = 0;
  } else if (previous_age_ >= 0) {
    ++previous_age_;
  }
}

}  // namespace mocap
