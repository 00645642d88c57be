#include "service/pipeline/pose_filter.h"

#include <algorithm>
#include <cmath>
#include <deque>
#include <filesystem>
#include <map>
#include <memory>
#include <mutex>
#include <optional>
#include <vector>

#include "denoise/channel_layout.h"
#include "denoise/evaluation.h"
#include "denoise/model.h"
#include "denoise/offline_filter.h"
#include "denoise/streaming_denoiser.h"
#include "ik/input_error.h"
#include "service/config_reader.h"
#include "service/data_paths.h"

namespace mocap {

// The model's noise gate (FilterConfig::noise_gate_*): each input frame is kept until its
// filtered frame comes out, with the share of the network's correction it gets from the
// subject's noise up to it (a running mean of the reprojection error over
// kNoiseGateSeconds); out = input + share * (network - input), rotations the short way round.
class NoiseGate {
 public:
  static constexpr double kNoiseGateSeconds = 1.0;

  // `high_px`: FilterConfig::NoiseGateHighPx at the filter's lookahead.
  NoiseGate(const FilterConfig& c, double high_px, const Skeleton& skeleton, double fps)
      : low_px_(c.noise_gate_low_px),
        high_px_(high_px),
        rate_(std::min(1.0, 1.0 / (fps * kNoiseGateSeconds))),
        channels_(skeleton.num_channels()),
        rotation_(channels_, 0) {
    for (int i : skeleton.RotationChannelIndices()) rotation_[i] = 1;
  }
  bool on() const { return high_px_ > 0; }

  // The next input frame (null channels: invalid); noise_px not above 0 (no keypoint was
  // triangulated, or the input has no cameras) or not finite: not measured.
  void Keep(const double* channels, bool reset, double noise_px) {
    if (reset) mean_px_ = -1;
    if (channels && std::isfinite(noise_px) && noise_px > 0)
      mean_px_ = mean_px_ < 0 ? noise_px : mean_px_ + rate_ * (noise_px - mean_px_);
    Held& h = held_.emplace_back();
    if (!spare_.empty()) {
      h.channels.swap(spare_.back());
      spare_.pop_back();
    }
    h.valid = channels != nullptr;
    if (h.valid) h.channels.assign(channels, channels + channels_);
    // Unmeasured (no reprojection error known): the network's output, as without a gate.
    h.share = mean_px_ < 0 ? 1.0
                           : std::clamp((mean_px_ - low_px_) / (high_px_ - low_px_), 0.0, 1.0);
    ++inputs_;
  }

  // The filtered frame of input `index` (inputs count from 0), blended with that input.
  void Apply(int64_t index, bool valid, double* out) {
    // held_ holds the newest inputs; the oldest ones before `index` are gone for good.
    while (!held_.empty() && inputs_ - static_cast<int64_t>(held_.size()) < index) {
      spare_.push_back(std::move(held_.front().channels));
      held_.pop_front();
    }
    if (held_.empty() || inputs_ - static_cast<int64_t>(held_.size()) != index || !valid ||
        !held_.front().valid)
      return;
    const Held& h = held_.front();
    for (int i = 0; i < channels_; ++i) {
      const double d = rotation_[i] ? std::remainder(out[i] - h.channels[i], 360.0)
                                    : out[i] - h.channels[i];
      out[i] = h.channels[i] + h.share * d;
    }
  }

 private:
  struct Held {
    std::vector<double> channels;
    bool valid = false;
    double share = 1.0;
  };
  double low_px_, high_px_, rate_;
  int channels_;
  std::vector<uint8_t> rotation_;
  double mean_px_ = -1;  // running mean of the reprojection error; < 0: none yet
  int64_t inputs_ = 0;   // frames kept so far
  std::deque<Held> held_;  // the newest inputs, oldest first
  std::vector<std::vector<double>> spare_;  // buffers of frames gone out, for the next ones
};

// The model's smoothing (FilterConfig::smoothing_ms): the network's output frames, in order,
// through SmoothingFilter at a lookahead of SmoothingFrames (taken from the filter's). The
// feature joints' rotations are filtered as rotations, each joint's 6D rotation component by
// component, and written back as the Euler angles nearest the frame's own (Euler channels
// filtered one by one blend two far-apart triples near a gimbal lock: ZeroPhaseTakeRot6d); the
// other channels as they are. A frame's validity travels with it. A gap in the frame numbers
// (the denoiser reset and dropped what it held) restarts the filter, so nothing is blended
// across the restart; the frames it held then are dropped with the denoiser's.
class Smoother {
 public:
  Smoother(const FilterParams& params, const Skeleton& skeleton, int lookahead, double fps)
      : lookahead_(lookahead),
        channels_(skeleton.num_channels()),
        layout_(ChannelLayout::FromSkeleton(skeleton)),
        six_(6 * layout_.num_joints()),
        width_(six_ + static_cast<int>(layout_.root_channels.size())),
        last_(width_),
        smoothed_(width_),
        angles_(layout_.num_angles()),
        out_angles_(layout_.num_angles()) {
    std::vector<bool> angle(width_, false);
    for (size_t r = 0; r < layout_.root_channels.size(); ++r)
      angle[six_ + r] = layout_.root_channel_is_angle[r];
    filter_ = StreamFilter(params, width_, lookahead, fps, std::move(angle));
  }
  int lookahead() const { return lookahead_; }
  // Frames pushed and not emitted yet.
  int waiting() const { return static_cast<int>(held_.size()); }

  // The next network output (`frame`: its input's number); true when the frame `lookahead`
  // before it is ready in `out` (which may be `in`).
  bool Push(const double* in, bool valid, int64_t frame, double* out, bool* out_valid,
            int64_t* out_index) {
    if (restart_ || (!held_.empty() && frame != held_.back().frame + 1)) {
      filter_.Reset();
      held_.clear();
      restart_ = false;
    }
    Encode(in, last_.data());
    Held& h = held_.emplace_back();
    if (!spare_.empty()) {
      h.channels.swap(spare_.back());
      spare_.pop_back();
    }
    h.frame = frame;
    h.valid = valid;
    h.channels.assign(in, in + channels_);
    return filter_.Push(last_.data(), smoothed_.data()) && Emit(out, out_valid, out_index);
  }
  // One held frame, the last input held in place of the missing future; false when none is.
  // The next Push starts over.
  bool Flush(double* out, bool* out_valid, int64_t* out_index) {
    restart_ = true;
    // A segment shorter than the lookahead takes more than one pad before its first frame.
    while (!held_.empty()) {
      if (filter_.Push(last_.data(), smoothed_.data())) return Emit(out, out_valid, out_index);
    }
    return false;
  }
  void Reset() {
    restart_ = true;
    held_.clear();
  }

 private:
  struct Held {
    int64_t frame = 0;
    bool valid = false;
    std::vector<double> channels;  // the network's output, unsmoothed
  };

  // A frame's channels -> the filter's: 6D per feature joint, then the other channels.
  void Encode(const double* frame, double* encoded) {
    layout_.AnglesFromFrame(frame, angles_.data());
    AnglesToRot6d(layout_, angles_.data(), encoded);
    for (size_t r = 0; r < layout_.root_channels.size(); ++r)
      encoded[six_ + r] = frame[layout_.root_channels[r]];
  }

  // The filter's output is the oldest frame held: decoded near its own rotations into `out`.
  bool Emit(double* out, bool* out_valid, int64_t* out_index) {
    const Held& h = held_.front();
    std::copy(h.channels.begin(), h.channels.end(), out);
    layout_.AnglesFromFrame(h.channels.data(), angles_.data());
    Rot6dToAngles(layout_, smoothed_.data(), angles_.data(), out_angles_.data());
    layout_.AnglesToFrame(out_angles_.data(), out);
    for (size_t r = 0; r < layout_.root_channels.size(); ++r)
      out[layout_.root_channels[r]] = smoothed_[six_ + r];
    *out_index = h.frame;
    *out_valid = h.valid;
    spare_.push_back(std::move(held_.front().channels));
    held_.pop_front();
    return true;
  }

  int lookahead_, channels_;
  ChannelLayout layout_;
  int six_, width_;  // 6D values per frame; the filter's channels per frame
  StreamFilter filter_;
  std::vector<double> last_, smoothed_;  // the newest input and the filter's output, encoded
  std::vector<double> angles_, out_angles_;
  std::deque<Held> held_;                   // oldest first
  std::vector<std::vector<double>> spare_;  // buffers of frames gone out, for the next ones
  bool restart_ = false;
};

struct PoseFilter::Impl {
  StreamingDenoiser denoiser;
  std::optional<NoiseGate> gate;     // kind model with the gate on
  std::optional<Smoother> smoother;  // kind model with smoothing
  explicit Impl(StreamingDenoiser d) : denoiser(std::move(d)) {}
};

namespace {

template <typename F>
auto InField(const std::string& field, F&& f) -> decltype(f()) {
  try {
    return f();
  } catch (const InputError& e) {
    throw WithFieldName(e, field);
  }
}

// The parameters shipped with the models: tuned on the camera chain's own output
// (`mocap tune-filters --pipeline-data`, realistic detector), else those tuned for the paper's
// noise, else the defaults. Read once, by the first filter built: a filter made later (a new
// subject's, while the pipeline runs) reads no file.
const TunedFilters& ShippedTunedFilters() {
  static const TunedFilters shipped = [] {
    std::error_code ec;
    for (const char* name : {"/filters-pipeline.json", "/filters-paper.json"}) {
      const std::string path = BundledModelsDir() + name;
      if (std::filesystem::exists(path, ec)) return TunedFilters::Load(path);
    }
    return TunedFilters::Defaults();
  }();
  return shipped;
}

// The root's translation (and a placement root's rotation) as the chain measures it: with a
// linear filter that uses the lookahead (Butterworth, Savitzky–Golay, Gaussian, whose parameters
// are in Hz and frames, not in the data's units), the rotations' own; with One Euro (its beta is
// in units per second) and with the model, the Butterworth tuned on the chain at this lookahead
// from L = 2 on, the Savitzky–Golay at L = 0 and 1 (it passes the IK's root through, delayed;
// with a model at L = 4 and 8 the Butterworth root halves the acceleration error the
// Savitzky–Golay left: 4.3 -> 3.3 mm/frame^2, 16.50 -> 16.48 mm). The fixed causal One Euro the
// library defaults to cost 2–3 mm of MPJPE at every lookahead (docs/mocapd.md, *The filter stage*).
// `rotations`: the rotations' classical filter, null for the model. `lookahead` is in frames
// of the stream at `fps` (the "2" is frames at the tuned rate, 67 ms).
FilterParams RootFilter(const FilterParams* rotations, int lookahead, double fps) {
  if (rotations != nullptr && rotations->kind != FilterKind::kOneEuro) return *rotations;
  const TunedFilters& tuned = ShippedTunedFilters();
  const FilterKind kind =
      tuned.TunedFrames(lookahead, fps) >= 2 ? FilterKind::kButterworth : FilterKind::kSavgol;
  FilterParams root = tuned.GetAt(kind, lookahead, fps);
  root.kind = kind;
  return root;
}

}  // namespace

// DenoiserModel::Run is const and may be shared (FastNet's scratch is per thread).
std::shared_ptr<const DenoiserModel> SharedModel(const std::string& path) {
  static std::mutex mutex;
  static std::map<std::string, std::weak_ptr<const DenoiserModel>> loaded;
  const std::lock_guard<std::mutex> lock(mutex);
  std::weak_ptr<const DenoiserModel>& slot = loaded[path];
  if (std::shared_ptr<const DenoiserModel> model = slot.lock()) return model;
  auto model = std::make_shared<const DenoiserModel>(DenoiserModel::Load(path));
  slot = model;
  return model;
}

double GateNoisePx(double reprojection_px, int views) {
  if (!(reprojection_px > 0) || views < 2) return reprojection_px;
  auto kept = [](double n) { return std::sqrt((2 * n - 3) / (2 * n)); };
  return reprojection_px * kept(8) / kept(views);
}

FilterParams ShippedZeroPhase() {
  FilterParams p = ShippedTunedFilters().zero_phase;
  p.kind = FilterKind::kButterworth;
  return p;
}

FilterParams SmoothingFilter(int frames, double fps) {
  FilterParams params = ShippedTunedFilters().GetAt(FilterKind::kButterworth, frames, fps);
  params.kind = FilterKind::kButterworth;
  return params;
}

int SmoothingFrames(const FilterConfig& c, int lookahead, double fps) {
  const long reach = std::lround(c.smoothing_ms * fps / 1000.0);
  return reach > 0 && 4 * reach <= lookahead ? static_cast<int>(reach) : 0;
}

int LookaheadFrames(const FilterConfig& c, double fps) {
  if (!c.lookahead_ms) return c.lookahead;
  const long frames = std::lround(*c.lookahead_ms * fps / 1000.0);
  if (frames > 63) {
    throw InputError("filter.lookahead_ms", "is " + std::to_string(frames) + " frames at " +
                                                std::to_string(fps) + " fps (at most 63)");
  }
  return static_cast<int>(frames);
}

PoseFilter::PoseFilter(const FilterConfig& c, const Skeleton& skeleton, double fps)
    : name_(c.kind) {
  const int lookahead = LookaheadFrames(c, fps);
  // kind model with smoothing: the network gets the lookahead's first part, the smoother the
  // rest (SmoothingFrames).
  const int smooth = c.kind == "model" ? SmoothingFrames(c, lookahead, fps) : 0;
  StreamingConfig config;
  config.lookahead = lookahead - smooth;
  config.fps = fps;
  config.window = std::max(c.window, lookahead + 1);  // history, and the frames waited for
  config.max_subjects = 1;
  config.allow_fps_mismatch = c.allow_fps_mismatch;
  config.anchor_centroid = c.anchor_centroid;
  config.ensemble_sigma_ms = smooth > 0 ? 0 : c.ensemble_sigma_ms;  // one or the other
  std::shared_ptr<const DenoiserModel> model;
  if (c.kind == "model") {
    config.backend = StreamingConfig::Backend::kModel;
    config.root_filter = RootFilter(nullptr, config.lookahead, fps);
    model = InField("filter.model", [&] { return SharedModel(c.model); });
  } else {
    config.backend = StreamingConfig::Backend::kFilter;
    const std::optional<FilterKind> kind = ParseFilterKind(c.kind);
    MOCAP_CHECK(kind.has_value());  // the config only lets known names through
    FilterParams params =
        InField("filter.kind", [&] { return ShippedTunedFilters().GetAt(*kind, lookahead, fps); });
    params.kind = *kind;
    if (c.min_cutoff_hz) params.min_cutoff_hz = *c.min_cutoff_hz;
    if (c.beta) params.beta = *c.beta;
    if (c.d_cutoff_hz) params.d_cutoff_hz = *c.d_cutoff_hz;
    if (c.order) params.order = *c.order;
    if (c.cutoff_hz) params.cutoff_hz = *c.cutoff_hz;
    if (c.past) params.past = *c.past;
    if (c.degree) params.degree = *c.degree;
    if (c.sigma_frames) params.sigma_frames = *c.sigma_frames;
    InField("filter", [&] {
      params.Check(fps);
      return 0;
    });
    config.filter = params;
    // "none" means none: the root channels pass unchanged too (the bvh source, tests).
    config.root_filter = RootFilter(&params, lookahead, fps);
  }
  impl_ = std::make_unique<Impl>(InField(c.kind == "model" ? "filter.model" : "filter", [&] {
    return StreamingDenoiser(skeleton, config, model);
  }));
  if (c.kind == "model") {
    NoiseGate gate(c, c.NoiseGateHighPx(lookahead), skeleton, fps);
    if (gate.on()) impl_->gate.emplace(std::move(gate));
    if (smooth > 0) {
      impl_->smoother.emplace(SmoothingFilter(smooth, fps), skeleton, smooth, fps);
    }
  }
}

PoseFilter::~PoseFilter() = default;

int PoseFilter::lookahead() const {
  return impl_->denoiser.lookahead() + (impl_->smoother ? impl_->smoother->lookahead() : 0);
}
double PoseFilter::frames_per_sample() const { return impl_->denoiser.frames_per_sample(); }

int PoseFilter::waiting() const {
  return impl_->denoiser.waiting(0) + (impl_->smoother ? impl_->smoother->waiting() : 0);
}

bool PoseFilter::Push(const double* channels, bool valid, bool reset, double* out, bool* out_valid,
                      int64_t* out_index, double noise_px) {
  if (impl_->gate) impl_->gate->Keep(valid ? channels : nullptr, reset, noise_px);
  StreamInput input;
  input.kind = valid ? StreamInputKind::kFrame : StreamInputKind::kInvalid;
  input.channels = valid ? channels : nullptr;
  input.reset = reset;
  StreamOutput output;
  output.channels = out;
  if (reset && impl_->smoother) impl_->smoother->Reset();
  impl_->denoiser.Push(Span<const StreamInput>(&input, 1), Span<StreamOutput>(&output, 1));
  *out_valid = output.valid;
  *out_index = output.frame;
  if (output.ready && impl_->smoother)
    output.ready =
        impl_->smoother->Push(out, output.valid, output.frame, out, out_valid, out_index);
  if (output.ready && impl_->gate) impl_->gate->Apply(*out_index, *out_valid, out);
  return output.ready;
}

bool PoseFilter::Flush(double* out, bool* out_valid, int64_t* out_index) {
  StreamInput input;
  input.kind = StreamInputKind::kFlush;
  StreamOutput output;
  output.channels = out;
  // A segment shorter than the lookahead needs padding before its first frame comes out: pad
  // until one does, or nothing is left. A smoother takes the denoiser's frames until the
  // denoiser has none left; then the smoother's own come out.
  const int denoiser_lookahead = impl_->denoiser.lookahead();
  bool ready = false;
  for (int pad = 0; !ready && pad <= denoiser_lookahead && impl_->denoiser.waiting(0) > 0; ++pad) {
    impl_->denoiser.Push(Span<const StreamInput>(&input, 1), Span<StreamOutput>(&output, 1));
    if (!output.ready) continue;
    *out_valid = output.valid;
    *out_index = output.frame;
    ready = !impl_->smoother ||
            impl_->smoother->Push(out, output.valid, output.frame, out, out_valid, out_index);
    if (!ready) pad = -1;  // the smoother is filling up: the denoiser has more to give
  }
  if (!ready && impl_->smoother) ready = impl_->smoother->Flush(out, out_valid, out_index);
  if (ready && impl_->gate) impl_->gate->Apply(*out_index, *out_valid, out);
  return ready;
}

WholeTake FilterWholeTake(const FilterConfig& config, const Skeleton& skeleton, double fps,
                          const std::vector<double>& channels, const std::vector<uint8_t>& valid,
                          const std::vector<double>& noise_px) {
  const size_t frames = valid.size();
  const int num_channels = skeleton.num_channels();
  MOCAP_CHECK(channels.size() == frames * num_channels && noise_px.size() == frames);
  WholeTake out;
  out.channels = channels;
  out.valid = valid;
  if (config.kind == kZeroPhaseFilterName) {
    ZeroPhaseTake(ShippedZeroPhase(), skeleton, fps, valid, &out.channels);
    return out;
  }
  const bool model = config.kind == "model";
  FilterConfig streaming = config;
  if (model) {
    streaming.noise_gate_low_px = streaming.noise_gate_high_px = 0;  // the gate is last
    streaming.noise_gate_causal_high_px = 0;
    streaming.smoothing_ms = streaming.ensemble_sigma_ms = 0;  // the zero-phase pass smooths
  }
  PoseFilter filter(streaming, skeleton, fps);
  out.frames_per_sample = filter.frames_per_sample();
  std::vector<double> frame(num_channels);
  bool frame_valid;
  int64_t index;
  auto emit = [&] {
    std::copy(frame.begin(), frame.end(), out.channels.begin() + index * num_channels);
    out.valid[index] = frame_valid;
  };
  for (size_t f = 0; f < frames; ++f) {
    if (filter.Push(channels.data() + f * num_channels, valid[f], /*reset=*/false, frame.data(),
                    &frame_valid, &index, noise_px[f]))
      emit();
  }
  while (filter.Flush(frame.data(), &frame_valid, &index)) emit();
  if (!model) return out;
  ZeroPhaseTakeRot6d(ShippedZeroPhase(), skeleton, fps, out.valid, &out.channels);
  // The whole take is the lookahead: the gate's high end with one.
  NoiseGate gate(config, config.noise_gate_high_px, skeleton, fps);
  if (!gate.on()) return out;
  for (size_t f = 0; f < frames; ++f) {
    gate.Keep(valid[f] ? channels.data() + f * num_channels : nullptr, /*reset=*/false,
              noise_px[f]);
    gate.Apply(static_cast<int64_t>(f), out.valid[f], out.channels.data() + f * num_channels);
  }
  return out;
}

}  // namespace mocap
