#include "capture/reprojection.h"

#include <algorithm>
#include <cmath>

namespace mocap {

void ReprojectionHistogram::Add(const Camera& camera, Span<const Eigen::Vector3d> points,
                                Span<const Keypoint2D> detections, Span<const int> keypoints) {
  points_.clear();
  counted_.clear();
  for (const int k : keypoints) {
    if (k < 0 || static_cast<size_t>(k) >= points.size() ||
        static_cast<size_t>(k) >= detections.size())
      continue;
    if (!detections[k].detected() || !points[k].allFinite()) continue;
    points_.push_back(points[k]);
    counted_.push_back(k);
  }
  if (points_.empty()) return;
  pixels_.resize(points_.size());
  ProjectPoints(camera, Span<const Eigen::Vector3d>(points_), Span<Eigen::Vector2d>(pixels_));
  if (bins_.empty()) bins_.assign(kBins, 0);
  for (size_t i = 0; i < counted_.size(); ++i) {
    const Keypoint2D& d = detections[counted_[i]];
    const double px = (Eigen::Vector2d(d.x, d.y) - pixels_[i]).norm();
    if (!std::isfinite(px)) continue;
    const int bin = static_cast<int>(std::min<double>(px / kBinPx, kBins - 1));
    ++bins_[static_cast<size_t>(bin)];
    ++count_;
  }
}

void ReprojectionHistogram::Merge(const ReprojectionHistogram& other) {
  if (other.count_ == 0) return;
  if (bins_.empty()) bins_.assign(kBins, 0);
  for (size_t b = 0; b < other.bins_.size(); ++b) bins_[b] += other.bins_[b];
  count_ += other.count_;
}

double ReprojectionHistogram::Median() const {
  if (count_ == 0) return 0.0;
  const double half = static_cast<double>(count_) / 2.0;
  double below = 0;
  for (size_t b = 0; b < bins_.size(); ++b) {
    const double n = static_cast<double>(bins_[b]);
    if (n > 0 && below + n >= half) return kBinPx * (static_cast<double>(b) + (half - below) / n);
    below += n;
  }
  return kBinPx * kBins;
}

}  // namespace mocap
