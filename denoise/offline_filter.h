// Offline filtering of a whole take (`mocap process --filter butterworth_zero_phase`, `mocap
// eval-pipeline`): every frame is known before any is written, so the filter can look both
// ways and delays nothing.
//
// ZeroPhaseTake runs the forward-backward Butterworth (FiltFiltZeroPhase) over every channel of
// a take: rotations unwrapped along time first (a wrap at +-180 is not a step), positions as
// they are. The take is cut into segments at gaps of more than max_gap_frames lost frames (a
// performer lost and found again is another segment, filtered on its own, as a streaming
// filter starts over after a reset); within a segment each lost frame (the fit failed) is first
// filled, channel by channel, linearly between the tracked frames around it, so the filter does
// not ring on a held pose. Lost frames outside every segment keep their values.
#pragma once

#include <cstdint>
#include <vector>

#include "denoise/filters.h"
#include "ik/skeleton.h"

namespace mocap {

// The name the commands give this filter (--filter, --methods).
inline constexpr char kZeroPhaseFilterName[] = "butterworth_zero_phase";

// channels: frame-major, skeleton.num_channels() per frame, tracked.size() frames; rotations in
// degrees (written back unwrapped: continuous along time). butterworth: order and cutoff (its
// kind is not read); throws InputError("filter", ...) when they are unusable at `fps`.
void ZeroPhaseTake(const FilterParams& butterworth, const Skeleton& skeleton, double fps,
                   const std::vector<uint8_t>& tracked, std::vector<double>* channels,
                   int max_gap_frames = 8);

// ZeroPhaseTake with the feature joints' rotations (ChannelLayout) filtered as rotations: each
// joint's 6D rotation (the first two columns of its matrix, continuous everywhere) filtered
// component by component, orthonormalised and written back as the Euler angles nearest the
// frame's own (unwrapped). Euler channels filtered one by one blend two far-apart triples where
// a joint passes near its gimbal lock, a rotation neither frame has; this does not. The other
// channels as ZeroPhaseTake filters them.
void ZeroPhaseTakeRot6d(const FilterParams& butterworth, const Skeleton& skeleton, double fps,
                        const std::vector<uint8_t>& tracked, std::vector<double>* channels,
                        int max_gap_frames = 8);

}  // namespace mocap
