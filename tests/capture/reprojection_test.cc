#include "capture/reprojection.h"

#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <vector>

namespace mocap {
namespace {

// A distortion-free camera at the origin looking down +Z: a point (x, y, 1) lands on
// (fx x + cx, fy y + cy).
Camera Pinhole() {
  Camera c;
  c.name = "test";
  c.width = 1000;
  c.height = 1000;
  c.fx = c.fy = 1000.0;
  c.cx = c.cy = 500.0;
  return c;
}

// Keypoint k's point projects 1 + k px right of its detection: the distances are 1, 2, 3, ...
TEST(ReprojectionHistogram, TheMedianOfKnownDistancesAndWhatIsNotCounted) {
  const Camera camera = Pinhole();
  const int n = 6;
  std::vector<Eigen::Vector3d> points(n);
  std::vector<Keypoint2D> detections(n);
  for (int k = 0; k < n; ++k) {
    points[k] = Eigen::Vector3d(0.01 * k, 0.0, 1.0);  // lands on x = 500 + 10 k
    detections[k] = {static_cast<float>(500 + 10 * k - (1 + k)), 500.0f, 0.9f};
  }
  const std::vector<int> all = {0, 1, 2, 3, 4};  // keypoint 5 is not asked for
  ReprojectionHistogram h;
  EXPECT_EQ(h.Median(), 0.0);
  h.Add(camera, points, detections, all);
  ASSERT_EQ(h.count(), 5);
  // Distances 1..5: the median lies in the bin of 3 px, read to within a bin.
  EXPECT_NEAR(h.Median(), 3.0, ReprojectionHistogram::kBinPx);
  // Not detected, or a point that is not there (NaN), does not count.
  detections[0].confidence = 0.0f;
  points[1] = Eigen::Vector3d::Constant(std::numeric_limits<double>::quiet_NaN());
  ReprojectionHistogram partial;
  partial.Add(camera, points, detections, all);
  EXPECT_EQ(partial.count(), 3);  // 3, 4, 5 px
  EXPECT_NEAR(partial.Median(), 4.0, ReprojectionHistogram::kBinPx);
  // Merging adds the counts: 1..5 and 3..5 have the median 3.5 (between bins 3 and 4 px).
  h.Merge(partial);
  EXPECT_EQ(h.count(), 8);
  EXPECT_GT(h.Median(), 3.0 - ReprojectionHistogram::kBinPx);
  EXPECT_LT(h.Median(), 4.0 + ReprojectionHistogram::kBinPx);
  // Farther than the histogram reaches: counted in its last bin.
  detections[2].x -= 1000.0f;
  ReprojectionHistogram far;
  far.Add(camera, points, detections, std::vector<int>{2});
  EXPECT_EQ(far.count(), 1);
  EXPECT_GE(far.Median(), ReprojectionHistogram::kBinPx * (ReprojectionHistogram::kBins - 1));
}

}  // namespace
}  // namespace mocap
