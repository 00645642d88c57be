#include "denoise/offline_filter.h"

#include <gtest/gtest.h>

#include <cmath>
#include <vector>

#include "denoise/channel_layout.h"
#include "ik/input_error.h"
#include "ik/rotation.h"
#include "tests/denoise/test_clips.h"

namespace mocap {
namespace {

constexpr double kFps = 30.0;
constexpr double kPi = 3.14159265358979323846;

FilterParams Butterworth(int order, double cutoff_hz) {
  FilterParams p;
  p.kind = FilterKind::kButterworth;
  p.order = order;
  p.cutoff_hz = cutoff_hz;
  return p;
}

// `frames` copies of the clip's first frame.
std::vector<double> Still(const Bvh& bvh, int frames) {
  const int n = bvh.skeleton.num_channels();
  std::vector<double> take(static_cast<size_t>(frames) * n);
  for (int f = 0; f < frames; ++f)
    std::copy(bvh.motion.frame(0), bvh.motion.frame(0) + n, take.begin() + f * n);
  return take;
}

// A rotation that swings across +-180 comes out as the same swing, continuous, where filtering
// the wrapped values would have averaged 179 and -179 to 0; a position is filtered as it is.
TEST(ZeroPhaseTake, FiltersRotationsAcrossTheWrapAndPositionsAsTheyAre) {
  const Bvh& bvh = test::WalkClip();
  const Skeleton& skeleton = bvh.skeleton;
  const int n = skeleton.num_channels(), frames = 150;
  const int rotation = skeleton.RotationChannelIndices()[3];
  ASSERT_TRUE(skeleton.channels(0).has_position());
  const int position = skeleton.channels(0).position[0];
  std::vector<double> take = Still(bvh, frames), swing(frames), step(frames);
  for (int f = 0; f < frames; ++f) {
    swing[f] = 175 + 20 * std::sin(2 * kPi * 0.5 * f / kFps);  // 155..195 degrees
    take[static_cast<size_t>(f) * n + rotation] = WrapDeg(swing[f]);
    step[f] = f < frames / 2 ? 0 : 100;
    take[static_cast<size_t>(f) * n + position] = step[f];
  }
  const std::vector<uint8_t> tracked(frames, 1);
  std::vector<double> filtered = take;
  ZeroPhaseTake(Butterworth(2, 4.0), skeleton, kFps, tracked, &filtered);

  std::vector<double> expected_step = step;
  FiltFiltZeroPhase(2, 4.0, kFps, expected_step.data(), frames);
  for (int f = 0; f < frames; ++f) {
    const double r = filtered[static_cast<size_t>(f) * n + rotation];
    // 0.5 Hz passes a 4 Hz low-pass both ways unchanged and in phase: the swing itself, up to
    // the turn the first frame was written in.
    EXPECT_NEAR(r, NearestTurn(swing[f], r), 0.2) << "frame " << f;
    if (f > 0) {
      EXPECT_LT(std::abs(r - filtered[static_cast<size_t>(f - 1) * n + rotation]), 5.0);
    }
    EXPECT_NEAR(filtered[static_cast<size_t>(f) * n + position], expected_step[f], 1e-9);
  }
  EXPECT_GT(std::abs(expected_step[frames / 2] - step[frames / 2]), 10.0);  // the step was smoothed
}

// Lost frames: a short gap is filled between its neighbours before filtering (no ringing on a
// held pose); a long one cuts the take in two segments filtered apart, and keeps its values.
TEST(ZeroPhaseTake, FillsShortGapsAndFiltersAcrossLongOnesApart) {
  const Bvh& bvh = test::WalkClip();
  const Skeleton& skeleton = bvh.skeleton;
  const int n = skeleton.num_channels(), frames = 140;
  const int c = skeleton.RotationChannelIndices()[4];
  std::vector<double> take = Still(bvh, frames);
  std::vector<uint8_t> tracked(frames, 1);
  auto value = [&](int f) -> double& { return take[static_cast<size_t>(f) * n + c]; };
  for (int f = 0; f < frames; ++f) value(f) = f < 80 ? 10.0 + 0.5 * f : 0.0;  // a ramp, then still
  for (int f = 40; f < 43; ++f) tracked[f] = 0, value(f) = 1000;              // 3 lost: filled
  for (int f = 80; f < 100; ++f) tracked[f] = 0, value(f) = 500;              // 20 lost: a cut
  std::vector<double> filtered = take;
  ZeroPhaseTake(Butterworth(2, 4.0), skeleton, kFps, tracked, &filtered, /*max_gap_frames=*/8);
  auto out = [&](int f) { return filtered[static_cast<size_t>(f) * n + c]; };
  for (int f = 0; f < 80; ++f) EXPECT_NEAR(out(f), 10.0 + 0.5 * f, 0.05) << "frame " << f;
  for (int f = 80; f < 100; ++f) EXPECT_EQ(out(f), 500) << "frame " << f;
  for (int f = 100; f < frames; ++f) EXPECT_NEAR(out(f), 0.0, 1e-9) << "frame " << f;

  // The same take with the long gap allowed: one segment, filled and filtered as one, so the
  // still part is reached by a filled line from where the ramp ended.
  std::vector<double> joined = take;
  ZeroPhaseTake(Butterworth(2, 4.0), skeleton, kFps, tracked, &joined, /*max_gap_frames=*/30);
  EXPECT_GT(std::abs(joined[static_cast<size_t>(100) * n + c]), 0.1);
  EXPECT_NEAR(joined[static_cast<size_t>(90) * n + c], 49.5 * 10 / 21, 0.5);  // the line, not 500
}

// Filtered as rotations, a joint's motion does not depend on how each frame's rotation is
// spelled in Euler angles: a slow swing written on the other branch (a + 180, 180 - b, c + 180,
// the same rotation) every third frame, as a decoder choosing the triple nearest a noisy
// reference near a gimbal lock can write it, comes out as the slow swing. Filtered channel by
// channel the two spellings are blended into rotations the joint never had.
TEST(ZeroPhaseTakeRot6d, FiltersRotationsWhateverEulerBranchEachFrameIsWrittenOn) {
  const Bvh& bvh = test::WalkClip();
  const Skeleton& skeleton = bvh.skeleton;
  const ChannelLayout layout = ChannelLayout::FromSkeleton(skeleton);
  const int n = skeleton.num_channels(), frames = 150, j = 3;
  const EulerOrder order = layout.orders[j];
  std::vector<double> take = Still(bvh, frames);
  std::vector<Eigen::Matrix3d> truth(frames);
  for (int f = 0; f < frames; ++f) {
    const double phase = 2 * kPi * 0.5 * f / kFps;
    Eigen::Vector3d euler(20 * std::sin(phase), 60 + 10 * std::cos(phase), 15);
    truth[f] = MatrixFromEuler(euler, order);
    if (f % 3 == 0) euler = Eigen::Vector3d(euler[0] + 180, 180 - euler[1], euler[2] + 180);
    ASSERT_LT(GeodesicDistanceDeg(MatrixFromEuler(euler, order), truth[f]), 1e-6);
    for (int k = 0; k < 3; ++k)
      take[static_cast<size_t>(f) * n + layout.angle_channels[3 * j + k]] = euler[k];
  }
  const std::vector<uint8_t> tracked(frames, 1);
  auto worst = [&](const std::vector<double>& filtered) {
    double deg = 0;
    for (int f = 0; f < frames; ++f) {
      Eigen::Vector3d euler;
      for (int k = 0; k < 3; ++k)
        euler[k] = filtered[static_cast<size_t>(f) * n + layout.angle_channels[3 * j + k]];
      deg = std::max(deg, GeodesicDistanceDeg(MatrixFromEuler(euler, order), truth[f]));
    }
    return deg;
  };
  std::vector<double> by_channel = take, as_rotation = take;
  ZeroPhaseTake(Butterworth(2, 4.0), skeleton, kFps, tracked, &by_channel);
  ZeroPhaseTakeRot6d(Butterworth(2, 4.0), skeleton, kFps, tracked, &as_rotation);
  EXPECT_GT(worst(by_channel), 30.0);
  EXPECT_LT(worst(as_rotation), 0.5);  // 0.5 Hz through a 4 Hz low-pass both ways
  // Each frame is written on the branch of its own input.
  for (int f = 0; f < frames; ++f) {
    const size_t c = static_cast<size_t>(f) * n + layout.angle_channels[3 * j + 1];
    EXPECT_NEAR(as_rotation[c], take[c], 2.0) << "frame " << f;
  }
  // Every other channel as ZeroPhaseTake gives it (here: the still pose, unchanged).
  for (size_t i = 0; i < take.size(); ++i) {
    const int c = static_cast<int>(i % n);
    bool joint_channel = false;
    for (int k = 0; k < 3; ++k) joint_channel |= c == layout.angle_channels[3 * j + k];
    if (!joint_channel) {
      ASSERT_NEAR(as_rotation[i], by_channel[i], 1e-6) << "channel " << c;
    }
  }
}

TEST(ZeroPhaseTake, RefusesAnUnusableCutoff) {
  const Bvh& bvh = test::WalkClip();
  std::vector<double> take = Still(bvh, 10);
  EXPECT_THROW(
      ZeroPhaseTake(Butterworth(2, 20.0), bvh.skeleton, kFps, std::vector<uint8_t>(10, 1), &take),
      InputError);
}

}  // namespace
}  // namespace mocap
