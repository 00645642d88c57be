// The temporal filter stage: denoise/StreamingDenoiser behind the small interface the
// processing thread needs, running either the denoising network (kind: model) or a classical
// filter (one_euro, butterworth, savgol, gaussian, none) on the joint rotations, with a
// classical filter on the root channels (none: nothing is filtered at all). A model's output may
// be smoothed inside the same lookahead (FilterConfig::smoothing_ms), and is then blended with
// its input by how noisy the capture is (FilterConfig::noise_gate_*). Frame t goes in, frame
// t - lookahead comes out once it is ready. Channel values in the skeleton's BVH
// channel order (rotations in degrees, continuous from frame to frame as the IK writes them).
#pragma once

#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "denoise/filters.h"
#include "ik/skeleton.h"
#include "service/config.h"

namespace mocap {

// The config's lookahead in frames of a stream at `fps` (lookahead_ms when set, else
// lookahead); throws InputError naming filter.lookahead_ms beyond 63 frames.
int LookaheadFrames(const FilterConfig& config, double fps);

// kind model: the lookahead of the filter run on the network's output
// (FilterConfig::smoothing_ms): round(smoothing_ms x fps / 1000) frames where the filter's
// lookahead is at least four times that, so the network keeps three quarters of it or more
// (the smoother cost the network's lookahead more MPJPE than it gained at 67 of 133 ms on the
// training styles' faster motion, docs/denoiser.md); else 0: none.
int SmoothingFrames(const FilterConfig& config, int lookahead, double fps);

// That filter at `frames` of lookahead: the Butterworth tuned on the chain's output at that
// lookahead (models/filters-pipeline.json; at 30 fps 2nd order, 5 Hz at 2 frames), a forward
// pass with a backward pass over its newest outputs. Until 2026-12-24 a Gaussian (sigma 0.75
// of the frames), which blurred fast motion (docs/denoiser.md).
FilterParams SmoothingFilter(int frames, double fps);

// The offline zero-phase Butterworth's order and cutoff as shipped: tuned on the camera chain's
// own output (models/filters-pipeline.json, `zero_phase`), else for the paper's noise, else the
// defaults (denoise/offline_filter.h runs it).
FilterParams ShippedZeroPhase();

// What the model's noise gate reads from a frame's triangulation: its mean reprojection error
// (px) scaled to what 8 views would leave. A least-squares point fitted to n views keeps
// sqrt((2n - 3) / 2n) of the detector's noise in its residual (0.79 at 4 views, 0.90 at 8; on
// 20 train files the mean error on 4 cameras is 0.87x that on 8 at every noise scale), so
// without the scaling the gate's ends would mean less noise on a smaller rig. `views`: the
// cameras the frame was triangulated from. Not above 0 (not measured), or fewer than 2 views:
// returned as it is.
double GateNoisePx(double reprojection_px, int views);

class DenoiserModel;

// The model file at `path`, loaded once while anything holds it: a filter built later (a new
// subject's, while the pipeline runs; the next performer's take in `mocap process`) shares the
// network instead of reading the file again. Freed with the last holder. Throws as
// DenoiserModel::Load does.
std::shared_ptr<const DenoiserModel> SharedModel(const std::string& path);

class PoseFilter {
 public:
  // Throws InputError naming the filter.* field when the filter cannot be built (a model file
  // that does not load, or is for another skeleton or frame rate).
  PoseFilter(const FilterConfig& config, const Skeleton& skeleton, double fps);
  ~PoseFilter();

  // Pushes the next frame (`valid` false when the IK had no solution; `reset` when tracking
  // starts over, so nothing from before is blended in). Returns true when a frame is ready:
  // `out` (num_channels values) and *out_valid are written and *out_index says which input it
  // was (inputs count from 0; frames a reset discarded are never emitted). `noise_px`: the
  // frame's mean reprojection error, for a model's noise gate (FilterConfig::noise_gate_*);
  // not above 0: not measured (the network's output goes out, as without a gate).
  bool Push(const double* channels, bool valid, bool reset, double* out, bool* out_valid,
            int64_t* out_index, double noise_px = -1);
  // After the input ended (or before a reset): one of the frames still held back per call,
  // however short their segment; false when none is.
  bool Flush(double* out, bool* out_valid, int64_t* out_index);
  int lookahead() const;
  // Stream frames per window sample of a model (StreamingDenoiser::frames_per_sample).
  double frames_per_sample() const;
  // Frames pushed and not emitted yet (the newest ones).
  int waiting() const;
  // "model", "one_euro", ...
  const std::string& name() const { return name_; }

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  std::string name_;
};

// A whole take at once (`mocap process`; `mocap eval-pipeline`'s offline methods): every frame
// is known before any goes out, so the filter may look both ways.
//  - kind butterworth_zero_phase (kZeroPhaseFilterName): the input through the shipped
//    zero-phase Butterworth (ShippedZeroPhase, denoise/offline_filter.h), nothing else;
//  - kind model: the network at the config's lookahead as PoseFilter runs it (without its
//    smoothing_ms), its output then smoothed over the take by the same zero-phase Butterworth,
//    each joint's rotation as a 6D rotation (ZeroPhaseTakeRot6d), then blended with the input
//    by the noise gate at its high end with a lookahead (the gate last, so that a clean capture
//    still passes as it is);
//  - any other kind: PoseFilter frame by frame, flushed at the end.
// `channels` frame-major (skeleton.num_channels() per frame), `valid` per frame (the IK's),
// `noise_px` per frame as PoseFilter::Push takes it. Throws as PoseFilter does.
struct WholeTake {
  std::vector<double> channels;  // frame-major
  std::vector<uint8_t> valid;    // per frame: its input was valid
  double frames_per_sample = 1;  // PoseFilter::frames_per_sample
};
WholeTake FilterWholeTake(const FilterConfig& config, const Skeleton& skeleton, double fps,
                          const std::vector<double>& channels, const std::vector<uint8_t>& valid,
                          const std::vector<double>& noise_px);

}  // namespace mocap
