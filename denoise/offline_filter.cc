#include "denoise/offline_filter.h"

#include <algorithm>

#include "ik/input_error.h"
#include "ik/rotation.h"

namespace mocap {

void ZeroPhaseTake(const FilterParams& butterworth, const Skeleton& skeleton, double fps,
                   const std::vector<uint8_t>& tracked, std::vector<double>* channels,
                   int max_gap_frames) {
  FilterParams params = butterworth;
  params.kind = FilterKind::kButterworth;
  params.Check(fps);
  const int num_channels = skeleton.num_channels();
  const int frames = static_cast<int>(tracked.size());
  MOCAP_CHECK(channels->size() == static_cast<size_t>(frames) * num_channels);
  std::vector<bool> is_angle(num_channels, false);
  for (int c : skeleton.RotationChannelIndices()) is_angle[c] = true;
  double* values = channels->data();
  auto at = [&](int frame, int c) -> double& {
    return values[static_cast<size_t>(frame) * num_channels + c];
  };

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
    const int count = end - begin;
    for (int c = 0; c < num_channels; ++c) {
      double* v = &at(begin, c);
      // Unwrap over the tracked frames only: a lost frame's value is about to be replaced.
      int previous = begin;
      for (int t = begin + 1; t < end; ++t) {
        if (!tracked[t]) continue;
        if (is_angle[c]) at(t, c) = NearestTurn(at(t, c), at(previous, c));
        for (int g = previous + 1; g < t; ++g) {  // fill the gap between them linearly
          const double w = static_cast<double>(g - previous) / (t - previous);
          at(g, c) = (1 - w) * at(previous, c) + w * at(t, c);
        }
        previous = t;
      }
      FiltFiltZeroPhase(params.order, params.cutoff_hz, fps, v, count, num_channels);
    }
    f = end;
  }
}

}  // namespace mocap
