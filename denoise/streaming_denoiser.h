// Streaming inference: one frame at a time per subject, output delayed by a lookahead.
//
// Each subject keeps its last T frames (T = the model's window). When frame t arrives, frame
// t - L is emitted (L = lookahead, 0..T-1): the network sees frames t-T+1..t and its output
// at position T-1-L is frame t - L. Subjects are batched into one network call per Push.
//  - Start-up: until T frames have arrived the window's past is the segment's first frame
//    repeated (the model is trained on such windows); frame s is emitted once s + L arrived.
//  - Gaps (IK failed, input kInvalid): the last valid frame is held in its place (the model
//    is trained on held gaps too) and the frame is emitted with valid = false. A gap longer
//    than max_gap_frames resets the subject.
//  - Reset (tracking lost, input.reset): the subject starts over; frames still waiting for
//    their lookahead are dropped (counted), nothing from before the reset reaches the new
//    segment, so there is no jump to smooth over.
//  - Flush (input kFlush, e.g. at the end of a recording): emits the oldest frame still
//    waiting, with the last frame held in place of the missing future.
// A stream at another rate than the model's (a 30 fps model at 50, 60 or 120 fps) keeps the
// window's time: each of its T samples is the mean of the stream over q = stream rate / model
// rate frames (2 whole frames at 60 fps; 1 2/3 at 50, a frame partly inside a sample counting
// by its part), so the window spans the time the model was trained on, the network still runs
// once per frame (its cost per frame does not grow with the rate) and frame t is read at its
// own time between the samples around it. The lookahead counts stream frames (0..q T - 1).
// With `ensemble`, each emitted frame is the mean of the predictions of all L + 1 windows
// that held it, each weighted by 1 + the frames it held after it (no extra network runs: one
// window per frame either way); a rot6d model's predictions are averaged as 6D rotations.
// Each window decodes a sample once, for all the frames that read it, so the cost of the
// L + 1 predictions hardly grows with the rate (whose lookahead in frames does).
// The root channels (translation and a placement root's rotation, see channel_layout.h) go
// through a classical filter, One Euro by default. The same class runs a classical filter
// on the rotations instead of the network (backend kFilter), so the daemon can run either.
// Per-frame work uses buffers allocated at construction.
#pragma once

#include <cstdint>
#include <memory>
#include <vector>

#include "denoise/channel_layout.h"
#include "denoise/filters.h"
#include "denoise/model.h"
#include "ik/skeleton.h"
#include "ik/span.h"

namespace mocap {

struct StreamingConfig {
  enum class Backend { kModel, kFilter };
  Backend backend = Backend::kModel;
  FilterParams filter;       // kFilter: the rotation filter
  FilterParams root_filter;  // root translation (and placement root rotation)
  int lookahead = 8;
  int window = 16;    // kFilter only (kModel: the model's window)
  double fps = 30.0;  // the stream's frame rate
  int max_gap_frames = 8;
  int max_subjects = 8;
  // Run a model on a stream it cannot read (FramesPerSample 0), a frame per sample.
  bool allow_fps_mismatch = false;
  // kModel: emit the mean of the predictions of every window that held the frame (the L + 1
  // windows ending at t - L .. t, the frame at positions T-1 .. T-1-L), each weighted by 1 +
  // the frames it held after the frame, instead of the last window's alone. Same cost (one
  // window per frame); steadier output.
  bool ensemble = true;
  // kModel with ensemble: each emitted frame's mean is then blended with its neighbours' by a
  // Gaussian of this sigma in time (ms), out to two sigmas and never past the lookahead: the
  // frames before as they were emitted (their means before this blend), the frames after as
  // the windows so far predicted them. It steadies the output without waiting longer; at
  // L = 0 there is no frame after and it is off. 0: none.
  double ensemble_sigma_ms = 0;
  // The root filter smooths the centroid of the body (the top feature joint's subtree), and
  // each output frame's root translation is set so that the output rotations keep the body
  // on that centroid; otherwise it smooths the top joint's own translation.
  // The IK fits the hips' rotation and translation together, and a noisy frame trades one
  // for the other: the body's centroid is steadier than the hips. A skeleton whose top
  // feature joint has no position channels is not anchored.
  bool anchor_centroid = true;

  StreamingConfig();
  // Throws InputError("streaming", ...) naming the bad field.
  void Check(int window_frames) const;
};

// A model reads a stream at kMinFramesPerSample times its rate or faster: below, its window's
// samples would lie more than two frames apart.
inline constexpr double kMinFramesPerSample = 0.5;

// The stream frames per window sample of a model trained at model_fps on a stream at
// stream_fps: their ratio, a whole number when within 1 % of one (1/0.0333333 s is 30 fps);
// 0 below kMinFramesPerSample (the model cannot read it).
double FramesPerSample(double stream_fps, double model_fps);

enum class StreamInputKind {
  kNone,     // no frame for this subject this time (it keeps its state)
  kFrame,    // a solved frame: `channels` holds the skeleton's num_channels values
  kInvalid,  // a frame happened but IK failed (no channels)
  kFlush,    // no new frame: emit the oldest waiting frame
};

struct StreamInput {
  StreamInputKind kind = StreamInputKind::kNone;
  const double* channels = nullptr;
  bool reset = false;  // start a new segment before this input
};

struct StreamOutput {
  double* channels = nullptr;  // caller-owned, num_channels values; written when ready
  bool ready = false;          // a frame was emitted
  bool valid = false;          // its input was a solved frame (not held in a gap)
  int64_t frame = -1;  // index of the emitted input frame, counting every kFrame/kInvalid input
};

struct StreamStats {
  int64_t frames = 0, invalid = 0, outputs = 0, resets = 0, gap_resets = 0, dropped = 0,
          network_runs = 0;
};

class StreamingDenoiser {
 public:
  // kModel needs `model` (it may be shared between denoisers); throws InputError when the
  // skeleton does not match the model, the config is bad or the stream's frame rate is not
  // one a model can read (FramesPerSample; unless allow_fps_mismatch).
  StreamingDenoiser(const Skeleton& skeleton, const StreamingConfig& config,
                    std::shared_ptr<const DenoiserModel> model = nullptr);
  ~StreamingDenoiser();
  StreamingDenoiser(StreamingDenoiser&&) noexcept;
  StreamingDenoiser& operator=(StreamingDenoiser&&) noexcept;

  int lookahead() const;
  int window() const;  // the model's (samples) or the classical filter's (frames)
  // Stream frames per window sample (1 but for a model at another rate than its own).
  double frames_per_sample() const;
  int max_subjects() const;
  int num_channels() const;
  const ChannelLayout& layout() const;
  // Frames of `subject` received but not yet emitted.
  int waiting(int subject) const;
  void Reset(int subject);

  // One input per subject 0..inputs.size()-1 (at most max_subjects); outputs[s] is written
  // for every subject (ready = false when nothing was emitted).
  void Push(Span<const StreamInput> inputs, Span<StreamOutput> outputs);

  const StreamStats& stats() const;

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace mocap
