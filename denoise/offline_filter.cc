#include "denoise/offline_filter.h"

#include <algorithm>

#include "denoise/channel_layout.h"
#include "ik/input_error.h"
#include "ik/rotation.h"

namespace mocap {

namespace {

// Calls segment(begin, end) for each run of frames [begin, end) from a tracked frame to a
// tracked frame with no gap of more than max_gap_frames lost frames inside.
template <typename F>
void ForEachSegment(const std::vector<uint8_t>& tracked, int max_gap_frames, F&& segment) {
  const int frames = static_cast<int>(tracked.size());
  int f = 0;
  while (f < frames) {
    while (f < frames && !tracked[f]) ++f;  // the segment's first tracked frame
    if (f == frames) break;
    const int begin = f;
    int end = f + 1;  // one past its last tracked frame
    for (int next = end; next < frames;) {
      if (tracked[next]) {
        end = ++next;
      } else {
        int gap_end = next;
        while (gap_end < frames && !tracked[gap_end]) ++gap_end;
        if (gap_end == frames || gap_end - next > max_gap_frames) break;
        next = gap_end;
      }
    }
    segment(begin, end);
    f = end;
  }
}

// Channel c of frames [begin, end) (stride num_channels from `values`): unwrapped over the
// tracked frames when an angle, and each lost frame filled linearly between the tracked ones
// around it (a lost frame's value is about to be replaced).
void FillChannel(const std::vector<uint8_t>& tracked, int begin, int end, bool angle,
                 int num_channels, int c, double* values) {
  auto at = [&](int frame) -> double& {
    return values[static_cast<size_t>(frame) * num_channels + c];
  };
  int previous = begin;
  for (int t = begin + 1; t < end; ++t) {
    if (!tracked[t]) continue;
    if (angle) at(t) = NearestTurn(at(t), at(previous));
    for (int g = previous + 1; g < t; ++g) {
      const double w = static_cast<double>(g - previous) / (t - previous);
      at(g) = (1 - w) * at(previous) + w * at(t);
    }
    previous = t;
  }
}

FilterParams CheckedButterworth(const FilterParams& butterworth, double fps) {
  FilterParams params = butterworth;
  params.kind = FilterKind::kButterworth;
  params.Check(fps);
  return params;
}

}  // namespace

void ZeroPhaseTake(const FilterParams& butterworth, const Skeleton& skeleton, double fps,
                   const std::vector<uint8_t>& tracked, std::vector<double>* channels,
                   int max_gap_frames) {
  const FilterParams params = CheckedButterworth(butterworth, fps);
  const int num_channels = skeleton.num_channels();
  MOCAP_CHECK(channels->size() == tracked.size() * num_channels);
  std::vector<bool> is_angle(num_channels, false);
  for (int c : skeleton.RotationChannelIndices()) is_angle[c] = true;
  double* values = channels->data();
  ForEachSegment(tracked, max_gap_frames, [&](int begin, int end) {
    for (int c = 0; c < num_channels; ++c) {
      FillChannel(tracked, begin, end, is_angle[c], num_channels, c, values);
      FiltFiltZeroPhase(params.order, params.cutoff_hz, fps,
                        values + static_cast<size_t>(begin) * num_channels + c, end - begin,
                        num_channels);
    }
  });
}

void ZeroPhaseTakeRot6d(const FilterParams& butterworth, const Skeleton& skeleton, double fps,
                        const std::vector<uint8_t>& tracked, std::vector<double>* channels,
                        int max_gap_frames) {
  const FilterParams params = CheckedButterworth(butterworth, fps);
  const ChannelLayout layout = ChannelLayout::FromSkeleton(skeleton);
  const int num_channels = skeleton.num_channels(), width = 6 * layout.num_joints();
  MOCAP_CHECK(channels->size() == tracked.size() * num_channels);
  // The take unwrapped and filled, unfiltered: each frame's rotations and the branch its
  // filtered ones are written on.
  std::vector<double> filled = *channels;
  std::vector<bool> is_angle(num_channels, false);
  for (int c : skeleton.RotationChannelIndices()) is_angle[c] = true;
  ForEachSegment(tracked, max_gap_frames, [&](int begin, int end) {
    for (int c = 0; c < num_channels; ++c)
      FillChannel(tracked, begin, end, is_angle[c], num_channels, c, filled.data());
  });
  // The channels the network does not see (positions, a placement root's rotation) as
  // ZeroPhaseTake filters them; the feature joints' are written again below.
  ZeroPhaseTake(butterworth, skeleton, fps, tracked, channels, max_gap_frames);
  std::vector<double> six, angles(layout.num_angles()), out(layout.num_angles());
  ForEachSegment(tracked, max_gap_frames, [&](int begin, int end) {
    const int count = end - begin;
    six.assign(static_cast<size_t>(count) * width, 0.0);
    for (int t = 0; t < count; ++t) {
      layout.AnglesFromFrame(filled.data() + static_cast<size_t>(begin + t) * num_channels,
                             angles.data());
      AnglesToRot6d(layout, angles.data(), six.data() + static_cast<size_t>(t) * width);
    }
    for (int k = 0; k < width; ++k)
      FiltFiltZeroPhase(params.order, params.cutoff_hz, fps, six.data() + k, count, width);
    for (int t = 0; t < count; ++t) {
      double* frame = channels->data() + static_cast<size_t>(begin + t) * num_channels;
      layout.AnglesFromFrame(filled.data() + static_cast<size_t>(begin + t) * num_channels,
                             angles.data());
      Rot6dToAngles(layout, six.data() + static_cast<size_t>(t) * width, angles.data(), out.data());
      layout.AnglesToFrame(out.data(), frame);
    }
  });
}

}  // namespace mocap
