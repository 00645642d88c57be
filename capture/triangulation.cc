#include "capture/triangulation.h"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>

#include "ik/input_error.h"

namespace mocap {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr int kMaxCameras = 32;
// Hypotheses whose consistency scores differ by less than this per scored view are equally
// good; the one nearer the rig's centre wins.
constexpr double kHypothesisTiePx = 20.0;

// The homogeneous least-squares point of a DLT system given by its normal matrix
// M = A^T A: the right singular vector of A's smallest singular value, which is M's
// eigenvector of the smallest eigenvalue. False for a point at infinity.
bool SolveDlt(const Eigen::Matrix4d& normal, Eigen::Vector3d* point) {
  const Eigen::SelfAdjointEigenSolver<Eigen::Matrix4d> solver(normal);
  const Eigen::Vector4d v = solver.eigenvectors().col(0);
  if (!(std::abs(v[3]) > 1e-12 * v.head<3>().norm())) return false;
  *point = v.head<3>() / v[3];
  return point->allFinite();
}

}  // namespace

void TriangulatorConfig::Check() const {
  const std::string source = "triangulation";
  if (!(min_confidence >= 0.0)) throw InputError(source, "min_confidence: must not be negative");
  if (!(max_reprojection_error_px > 0.0)) throw InputError(source, "max_reprojection_error_px: must be positive");
  if (min_views < 2) throw InputError(source, "min_views: a point needs at least 2 views");
  if (!(person_max_distance_px > 0.0)) throw InputError(source, "person_max_distance_px: must be positive");
  if (previous_pose_max_age < 0) throw InputError(source, "previous_pose_max_age: must not be negative");
}

Triangulator::Triangulator(const Rig& rig, const KeypointLayout& layout, const TriangulatorConfig& config)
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
  normal_.resize(n);
  active_.resize(n);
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
    UndistortPoints(rig_.cameras[c], pixels_[c], normalized_[c]);
  }
}

bool Triangulator::SolveKeypoint(int k, const FrameSet& set, const std::vector<int>& person,
                                 bool count_stats, Keypoint3D* out) {
  const int K = layout_.size();
  *out = Keypoint3D{};
  Eigen::Matrix4d sum = Eigen::Matrix4d::Zero();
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
    normal_[n].noalias() = (w * w) * (r1.transpose() * r1 + r2.transpose() * r2);
    sum += normal_[n];
    active_[n] = c;
    ++n;
  }
  if (n < config_.min_views) {
    if (count_stats) ++stats_.keypoints_unseen;
    return false;
  }

  // Squared reprojection error in pixels of view i (index into active_) for point X.
  auto error2 = [&](int i, const Eigen::Vector3d& X) {
    const int c = active_[i];
    const Eigen::Vector3d q = views_[c].P.leftCols<3>() * X + views_[c].P.col(3);
    if (!(q.z() > 1e-9)) return kInf;
    const Eigen::Vector2d& x = normalized_[c][static_cast<size_t>(person[c]) * K + k];
    return (q.head<2>() / q.z() - x).squaredNorm() * views_[c].focal_px * views_[c].focal_px;
  };

  uint32_t alive = 0;
  for (int i = 0; i < n; ++i) alive |= 1u << i;
  int count = n;
  const double max_error2 = config_.max_reprojection_error_px * config_.max_reprojection_error_px;
  for (;;) {
    Eigen::Vector3d X;
    double worst = kInf;
    double total = 0.0;
    if (SolveDlt(sum, &X)) {
      worst = 0.0;
      for (int i = 0; i < n; ++i) {
        if (!(alive & (1u << i))) continue;
        const double e2 = error2(i, X);
        worst = std::max(worst, e2);
        total += std::sqrt(e2);
      }
    }
    if (worst <= max_error2) {
      out->position_m = X;
      out->num_views = count;
      out->reprojection_error_px = static_cast<float>(total / count);
      double confidence = 0.0;
      for (int i = 0; i < n; ++i) {
        if (!(alive & (1u << i))) continue;
        const int c = active_[i];
        out->view_mask |= 1u << c;
        confidence += set.views[c].keypoints[static_cast<size_t>(person[c]) * K + k].confidence;
      }
      out->confidence = static_cast<float>(confidence / count * std::min(1.0, (count - 1) / 2.0));
      if (count_stats) ++stats_.keypoints_triangulated;
      return true;
    }
    if (count <= config_.min_views) break;
    // Drop the view whose removal leaves the smallest mean squared error.
    int best = -1;
    double best_score = kInf;
    for (int d = 0; d < n; ++d) {
      if (!(alive & (1u << d))) continue;
      Eigen::Vector3d Xd;
      if (!SolveDlt(sum - normal_[d], &Xd)) continue;
      double score = 0.0;
      for (int i = 0; i < n; ++i) {
        if (i == d || !(alive & (1u << i))) continue;
        score += error2(i, Xd);
      }
      if (score < best_score) {
        best_score = score;
        best = d;
      }
    }
    if (best < 0) break;
    alive &= ~(1u << best);
    sum -= normal_[best];
    --count;
    if (count_stats) ++stats_.views_rejected;
  }
  if (count_stats) ++stats_.keypoints_failed;
  *out = Keypoint3D{};
  return false;
}

void Triangulator::TriangulateAll(const FrameSet& set, const std::vector<int>& person, bool count_stats,
                                  KeypointFrame3D* out) {
  out->layout = &layout_;
  out->frame_number = set.frame_number;
  out->capture_time_ns = set.capture_time_ns;
  out->keypoints.resize(layout_.size());
  out->person_per_view = person;
  for (int k = 0; k < layout_.size(); ++k) SolveKeypoint(k, set, person, count_stats, &out->keypoints[k]);
}

double Triangulator::PersonDistancePx(const FrameSet& set, int c, int p,
                                      const KeypointFrame3D& reference) const {
  const int K = layout_.size();
  const View& v = views_[c];
  scratch_.clear();
  for (int k = 0; k < K; ++k) {
    const Keypoint3D& ref = reference.keypoints[k];
    if (!ref.valid()) continue;
    const Keypoint2D& kp = set.views[c].keypoints[static_cast<size_t>(p) * K + k];
    if (!kp.detected() || kp.confidence < config_.min_confidence) continue;
    const Eigen::Vector3d q = v.P.leftCols<3>() * ref.position_m + v.P.col(3);
    if (!(q.z() > 1e-9)) continue;
    const Eigen::Vector2d& x = normalized_[c][static_cast<size_t>(p) * K + k];
    scratch_.push_back((q.head<2>() / q.z() - x).norm() * v.focal_px);
  }
  if (scratch_.size() < 3) return kInf;
  const auto mid = scratch_.begin() + scratch_.size() / 2;
  std::nth_element(scratch_.begin(), mid, scratch_.end());
  return *mid;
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
      TriangulateAll(set, hypothesis_person_, false, &hypothesis_);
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
      if (!found || score < best_score - tie || (score <= best_score + tie && centre < best_centre)) {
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
  if (previous_age_ >= 0 && previous_age_ < config_.previous_pose_max_age && previous_.num_valid() >= 3) {
    reference = &previous_;
    ++stats_.person_by_previous_pose;
  }
  if (!reference && single >= 2) {
    for (int c = 0; c < rig_.size(); ++c) hypothesis_person_[c] = person_[c] >= 0 ? person_[c] : -1;
    TriangulateAll(set, hypothesis_person_, false, &reference_);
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
  MOCAP_CHECK(set.num_cameras() == rig_.size() && static_cast<int>(set.present.size()) == rig_.size());
  Undistort(set);
  ChoosePeople(set);
  TriangulateAll(set, person_, true, out);
  ++stats_.frames;
  if (out->num_valid() >= 3) {
    previous_ = *out;
    previous_age_ = 0;
  } else if (previous_age_ >= 0) {
    ++previous_age_;
  }
}

}  // namespace mocap
