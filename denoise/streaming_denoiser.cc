#include "denoise/streaming_denoiser.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>

#include "ik/fk.h"
#include "ik/input_error.h"
#include "ik/rotation.h"

namespace mocap {

StreamingConfig::StreamingConfig() {
  // The rotation filter of the kFilter backend: One Euro as `mocap tune-filters` tuned it for
  // the paper's noise on the dev split (models/filters-paper.json).
  filter.kind = FilterKind::kOneEuro;
  filter.min_cutoff_hz = 2.0;
  filter.beta = 0.0;
  filter.d_cutoff_hz = 1.0;
  root_filter.kind = FilterKind::kOneEuro;
  root_filter.min_cutoff_hz = 1.5;
  root_filter.beta = 0.05;
  root_filter.d_cutoff_hz = 1.0;
}

void StreamingConfig::Check(int window_frames) const {
  auto fail = [](const std::string& m) { throw InputError("streaming", m); };
  if (!(fps > 0)) fail("fps must be > 0");
  if (window_frames < 1) fail("window must be >= 1 frame");
  if (lookahead < 0 || lookahead >= window_frames) {
    fail("lookahead must lie in 0.." + std::to_string(window_frames - 1) + " (window " +
         std::to_string(window_frames) + "), got " + std::to_string(lookahead));
  }
  if (max_gap_frames < 0) fail("max_gap_frames must be >= 0");
  if (max_subjects < 1) fail("max_subjects must be >= 1");
  if (!(ensemble_sigma_ms >= 0 && ensemble_sigma_ms <= 1000))
    fail("ensemble_sigma_ms must lie in 0..1000");
  root_filter.Check(fps);
  if (backend == Backend::kFilter) filter.Check(fps);
}

double FramesPerSample(double stream_fps, double model_fps) {
  if (!(stream_fps > 0) || !(model_fps > 0)) return 0;
  const double ratio = stream_fps / model_fps;
  const double whole = std::round(ratio);
  if (whole >= 1 && std::fabs(ratio - whole) <= 0.01 * ratio) return whole;
  return ratio >= kMinFramesPerSample ? ratio : 0;
}

struct StreamingDenoiser::Impl {
  struct Subject {
    int64_t next_frame = 0;
    bool active = false;
    int64_t count = 0;    // frames appended in this segment (held and padding included)
    int64_t real = 0;     // kFrame/kInvalid frames appended
    int64_t emitted = 0;  // frames emitted
    int held = 0;         // consecutive invalid frames
    std::vector<double> angles, root;  // ring: slots x na, slots x nr
    std::vector<double> first;         // the segment's first angle vector
    std::vector<uint8_t> valid;
    std::vector<int64_t> frame;
    StreamFilter root_filter, rotation_filter;
    std::vector<double> root_out, rotation_out;
    // Ensembling: per frame of the last L + 1, the weighted sum of its predictions (width
    // values each: 6D rotations of a rot6d model, else angles) and the sum of their weights.
    std::vector<double> sum;
    std::vector<double> votes;
    // The blend (StreamingConfig::ensemble_sigma_ms): the means of the last `reach` frames
    // emitted, before their blend (ring: reach x width).
    std::vector<double> before;
    bool emit = false;      // a frame is due this Push
    bool appended = false;  // a frame was appended this Push
  };

  Skeleton skeleton;
  ChannelLayout layout;
  StreamingConfig config;
  std::shared_ptr<const DenoiserModel> model;
  Representation representation = Representation::kEuler;
  int window = 0, slots = 0, na = 0, nr = 0, features = 0;
  double step = 1;  // stream frames per window sample (the stream's rate / the model's)
  std::vector<Subject> subjects;
  std::vector<double> window_angles;  // T x na
  std::vector<float> batch_in, batch_out;
  std::vector<int> batch_subjects;
  std::vector<double> decoded, neighbour;
  // A rot6d model: the window's samples as orthonormal 6D per joint, each made once per window
  // (sample_ready[p] == window_stamp); a frame is read (between two samples at a rate faster
  // than the model's) and its predictions averaged as 6D rotations, and it is turned into
  // Euler angles once. width: the values per prediction, 6 x joints (else na).
  bool rot6d = false;
  int width = 0;
  std::vector<double> read, blended, next;
  // The blend's reach in frames (<= L) and weight at each distance 0..reach.
  int reach = 0;
  std::vector<double> blend_weight;
  std::vector<double> sample_6d;
  std::vector<int64_t> sample_ready;
  int64_t window_stamp = 0;
  StreamStats stats;
  // Centroid anchoring (StreamingConfig::anchor_centroid): the top feature joint, which has
  // its own position channels, and where they sit among the root values.
  int anchor_joint = -1;
  std::array<int, 3> anchor_root = {-1, -1, -1};
  WorldPose anchor_world;

  // The centroid of the anchor joint's subtree minus the joint's own position, in the frame of
  // the joint's parent (so it adds to the position channels): it depends on the rotations
  // alone, not on the joint's translation.
  Eigen::Vector3d AnchorOffset(const double* channels) {
    ForwardKinematics(skeleton, channels, &anchor_world);
    Eigen::Vector3d sum = Eigen::Vector3d::Zero();
    int count = 0;
    for (int j = anchor_joint; j < skeleton.num_joints(); ++j) {
      if (!skeleton.IsAncestorOrSelf(anchor_joint, j)) break;  // depth-first: the subtree ends
      sum += anchor_world.position[j];
      ++count;
    }
    const Eigen::Vector3d d = sum / count - anchor_world.position[anchor_joint];
    const int parent = skeleton.parent(anchor_joint);
    return parent < 0 ? d : Eigen::Vector3d(anchor_world.orientation[parent].conjugate() * d);
  }

  void ResetSubject(Subject& s) {
    if (s.active) {
      stats.dropped += s.real - s.emitted;
      ++stats.resets;
    }
    s.active = false;
    s.count = s.real = s.emitted = 0;
    s.held = 0;
    s.root_filter.Reset();
    s.rotation_filter.Reset();
  }

  const double* Slot(const std::vector<double>& ring, int64_t index, int width) const {
    return ring.data() + static_cast<size_t>(index % slots) * width;
  }

  // Appends one frame (angles, root values) to the subject's segment.
  void Append(Subject& s, const double* angles, const double* root, bool valid, int64_t frame,
              bool padding) {
    const size_t slot = static_cast<size_t>(s.count % slots);
    std::copy(angles, angles + na, s.angles.data() + slot * na);
    std::copy(root, root + nr, s.root.data() + slot * nr);
    s.valid[slot] = valid;
    s.frame[slot] = frame;
    if (s.count == 0) std::copy(angles, angles + na, s.first.begin());
    const bool root_ready = s.root_filter.Push(root, s.root_out.data());
    if (config.backend == StreamingConfig::Backend::kFilter)
      s.rotation_filter.Push(angles, s.rotation_out.data());
    ++s.count;
    s.appended = true;
    if (!padding) ++s.real;
    if (s.count >= s.emitted + config.lookahead + 1 && s.emitted < s.real) {
      MOCAP_CHECK(root_ready);
      s.emit = true;
    }
  }

  void Emit(Subject& s, const double* angles, StreamOutput& out) {
    const int64_t index = s.emitted++;
    const size_t slot = static_cast<size_t>(index % slots);
    double* channels = out.channels;
    MOCAP_CHECK(channels);
    for (int r = 0; r < nr; ++r) channels[layout.root_channels[r]] = s.root_out[r];
    layout.AnglesToFrame(angles, channels);
    if (anchor_joint >= 0) {
      // The filtered centroid, less where the filtered rotations put it.
      const Eigen::Vector3d offset = AnchorOffset(channels);
      const JointChannels& ch = skeleton.channels(anchor_joint);
      for (int k = 0; k < 3; ++k) channels[ch.position[k]] -= offset[k];
    }
    out.ready = true;
    out.valid = s.valid[slot];
    out.frame = s.frame[slot];
    ++stats.outputs;
  }
};

StreamingDenoiser::StreamingDenoiser(const Skeleton& skeleton, const StreamingConfig& config,
                                     std::shared_ptr<const DenoiserModel> model)
    : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  m.skeleton = skeleton;
  m.layout = ChannelLayout::FromSkeleton(skeleton);
  m.config = config;
  m.model = std::move(model);
  if (config.backend == StreamingConfig::Backend::kModel) {
    if (!m.model || !m.model->valid())
      throw InputError("streaming", "the model backend needs a model");
    const ModelInfo& info = m.model->info();
    m.model->CheckLayout(m.layout, "streaming");
    // A stream at another rate than the model's: each window spans the model's time, every
    // sample the mean of the stream over its share of it.
    if (const double step = FramesPerSample(config.fps, info.fps); step > 0) {
      m.step = step;
    } else if (!config.allow_fps_mismatch) {
      char message[320];
      std::snprintf(message, sizeof message,
                    "the model was trained at %.4g fps, the stream runs at %.4g fps: a model "
                    "reads a stream at %.4g times its rate or faster (%.4g fps and up; use a "
                    "model trained for this rate, a classical filter, or allow_fps_mismatch)",
                    info.fps, config.fps, kMinFramesPerSample, kMinFramesPerSample * info.fps);
      throw InputError("streaming", message);
    }
    m.window = info.window;
    m.representation = info.representation;
    m.features = info.num_features();
  } else {
    m.window = config.window;
  }
  // The window in stream frames: those it covers, and the lookahead it can hold.
  const double span = m.window * m.step;
  config.Check(static_cast<int>(std::floor(span + 1e-9)));
  m.na = m.layout.num_angles();
  m.nr = static_cast<int>(m.layout.root_channels.size());
  m.rot6d = config.backend == StreamingConfig::Backend::kModel &&
            m.representation == Representation::kRot6d;
  m.width = m.rot6d ? 6 * m.layout.num_joints() : m.na;
  m.slots = std::max(static_cast<int>(std::ceil(span - 1e-9)), config.lookahead + 1);
  m.subjects.resize(config.max_subjects);
  for (Impl::Subject& s : m.subjects) {
    s.angles.assign(static_cast<size_t>(m.slots) * m.na, 0.0);
    s.root.assign(static_cast<size_t>(m.slots) * m.nr, 0.0);
    s.first.assign(m.na, 0.0);
    s.valid.assign(m.slots, 0);
    s.frame.assign(m.slots, -1);
    s.root_filter = StreamFilter(config.root_filter, m.nr, config.lookahead, config.fps,
                                 m.layout.root_channel_is_angle);
    if (config.backend == StreamingConfig::Backend::kFilter) {
      s.rotation_filter = StreamFilter(config.filter, m.na, config.lookahead, config.fps,
                                       std::vector<bool>(m.na, true));
    }
    s.root_out.assign(m.nr, 0.0);
    s.rotation_out.assign(m.na, 0.0);
    s.sum.assign(static_cast<size_t>(config.lookahead + 1) * m.width, 0.0);
    s.votes.assign(config.lookahead + 1, 0.0);
  }
  m.window_angles.assign(static_cast<size_t>(m.window) * m.na, 0.0);
  m.batch_in.assign(static_cast<size_t>(config.max_subjects) * m.window * m.features, 0.0f);
  m.batch_out.assign(m.batch_in.size(), 0.0f);
  m.batch_subjects.reserve(config.max_subjects);
  m.decoded.assign(m.na, 0.0);
  m.neighbour.assign(m.na, 0.0);
  m.read.assign(m.width, 0.0);
  if (config.backend == StreamingConfig::Backend::kModel && config.ensemble &&
      config.ensemble_sigma_ms > 0) {
    const double sigma = config.ensemble_sigma_ms * config.fps / 1000.0;  // frames
    m.reach = std::min(config.lookahead, static_cast<int>(std::lround(2 * sigma)));
    for (int d = 0; d <= m.reach; ++d)
      m.blend_weight.push_back(std::exp(-0.5 * d * d / (sigma * sigma)));
    m.blended.assign(m.width, 0.0);
    m.next.assign(m.width, 0.0);
    for (Impl::Subject& s : m.subjects)
      s.before.assign(static_cast<size_t>(m.reach) * m.width, 0.0);
  }
  if (m.rot6d) {
    m.sample_6d.assign(static_cast<size_t>(m.window) * 6 * m.layout.num_joints(), 0.0);
    m.sample_ready.assign(m.window, -1);
  }
  if (config.anchor_centroid && m.layout.num_joints() > 0) {
    const int top = m.layout.joints[0];
    const JointChannels& ch = skeleton.channels(top);
    if (ch.has_position()) {
      for (int k = 0; k < 3; ++k) {
        const auto it = std::find(m.layout.root_channels.begin(), m.layout.root_channels.end(),
                                  ch.position[k]);
        MOCAP_CHECK(it != m.layout.root_channels.end());  // position channels are root channels
        m.anchor_root[k] = static_cast<int>(it - m.layout.root_channels.begin());
      }
      m.anchor_joint = top;
    }
  }
}

StreamingDenoiser::~StreamingDenoiser() = default;
StreamingDenoiser::StreamingDenoiser(StreamingDenoiser&&) noexcept = default;
StreamingDenoiser& StreamingDenoiser::operator=(StreamingDenoiser&&) noexcept = default;

int StreamingDenoiser::lookahead() const { return impl_->config.lookahead; }
int StreamingDenoiser::window() const { return impl_->window; }
double StreamingDenoiser::frames_per_sample() const { return impl_->step; }
int StreamingDenoiser::max_subjects() const { return impl_->config.max_subjects; }
int StreamingDenoiser::num_channels() const { return impl_->layout.num_channels; }
const ChannelLayout& StreamingDenoiser::layout() const { return impl_->layout; }
const StreamStats& StreamingDenoiser::stats() const { return impl_->stats; }

int StreamingDenoiser::waiting(int subject) const {
  const Impl::Subject& s = impl_->subjects.at(subject);
  return static_cast<int>(s.real - s.emitted);
}

void StreamingDenoiser::Reset(int subject) { impl_->ResetSubject(impl_->subjects.at(subject)); }

void StreamingDenoiser::Push(Span<const StreamInput> inputs, Span<StreamOutput> outputs) {
  Impl& m = *impl_;
  MOCAP_CHECK(inputs.size() <= m.subjects.size() && outputs.size() >= inputs.size());
  thread_local std::vector<double> angles, root;
  angles.resize(m.na);
  root.resize(m.nr);
  m.batch_subjects.clear();
  for (size_t i = 0; i < inputs.size(); ++i) {
    const StreamInput& in = inputs[i];
    StreamOutput& out = outputs[i];
    Impl::Subject& s = m.subjects[i];
    out.ready = false;
    s.emit = false;
    s.appended = false;
    if (in.reset) m.ResetSubject(s);
    switch (in.kind) {
      case StreamInputKind::kNone:
        continue;
      case StreamInputKind::kFrame: {
        MOCAP_CHECK(in.channels);
        ++m.stats.frames;
        const int64_t frame = s.next_frame++;
        if (!s.active) s.active = true;
        s.held = 0;
        m.layout.AnglesFromFrame(in.channels, angles.data());
        for (int r = 0; r < m.nr; ++r) root[r] = in.channels[m.layout.root_channels[r]];
        if (m.anchor_joint >= 0) {
          // The root filter smooths where the body is (its centroid), not one joint of it.
          const Eigen::Vector3d offset = m.AnchorOffset(in.channels);
          for (int k = 0; k < 3; ++k) root[m.anchor_root[k]] += offset[k];
        }
        m.Append(s, angles.data(), root.data(), true, frame, false);
        break;
      }
      case StreamInputKind::kInvalid: {
        ++m.stats.invalid;
        const int64_t frame = s.next_frame++;
        if (!s.active) continue;
        if (++s.held > m.config.max_gap_frames) {
          ++m.stats.gap_resets;
          m.ResetSubject(s);
          continue;
        }
        const int64_t last = s.count - 1;
        std::copy_n(m.Slot(s.angles, last, m.na), m.na, angles.data());
        std::copy_n(m.Slot(s.root, last, m.nr), m.nr, root.data());
        m.Append(s, angles.data(), root.data(), false, frame, false);
        break;
      }
      case StreamInputKind::kFlush: {
        if (!s.active || s.emitted >= s.real) continue;
        const int64_t last = s.count - 1;
        std::copy_n(m.Slot(s.angles, last, m.na), m.na, angles.data());
        std::copy_n(m.Slot(s.root, last, m.nr), m.nr, root.data());
        m.Append(s, angles.data(), root.data(), false, -1, true);
        break;
      }
    }
    if (m.config.backend == StreamingConfig::Backend::kFilter) {
      if (!s.emit) continue;
      const double* raw = m.Slot(s.angles, s.emitted, m.na);
      for (int a = 0; a < m.na; ++a) angles[a] = raw[a] + WrapDeg(s.rotation_out[a] - raw[a]);
      m.Emit(s, angles.data(), out);
      continue;
    }
    // The network runs on every new frame (also before the first emission), so with
    // ensembling each frame collects the predictions of all L + 1 windows that hold it.
    if (!s.appended || (!s.emit && !m.config.ensemble)) continue;
    // The window: the last T samples, each the mean of the stream over `step` frames of it
    // (one frame at the model's rate; frame g spans [g, g + 1), and a frame partly inside a
    // sample counts by its part), the segment's first frame standing in before its start.
    const int T = m.window;
    const double q = m.step;
    auto frame = [&](int64_t g) { return g < 0 ? s.first.data() : m.Slot(s.angles, g, m.na); };
    for (int p = 0; p < T; ++p) {
      double* sample = m.window_angles.data() + static_cast<size_t>(p) * m.na;
      const double hi = static_cast<double>(s.count) - (T - 1 - p) * q, lo = hi - q;
      const int64_t newest = static_cast<int64_t>(std::ceil(hi - 1e-9)) - 1;
      const double* anchor = frame(newest);
      std::copy(anchor, anchor + m.na, sample);
      for (int64_t g = newest - 1; g + 1 > lo + 1e-9; --g) {
        const double w =
            std::min(static_cast<double>(g + 1), hi) - std::max(static_cast<double>(g), lo);
        const double* src = frame(g);
        for (int a = 0; a < m.na; ++a) sample[a] += WrapDeg(src[a] - anchor[a]) * w / q;
      }
    }
    const size_t b = m.batch_subjects.size();
    EncodeWindow(m.representation, m.layout, m.window_angles.data(), T,
                 m.batch_in.data() + b * static_cast<size_t>(T) * m.features);
    m.batch_subjects.push_back(static_cast<int>(i));
  }
  if (m.batch_subjects.empty()) return;
  const int n = static_cast<int>(m.batch_subjects.size());
  m.model->Run(m.batch_in.data(), n, m.batch_out.data());
  ++m.stats.network_runs;
  const int T = m.window, L = m.config.lookahead;
  for (int b = 0; b < n; ++b) {
    const int i = m.batch_subjects[b];
    Impl::Subject& s = m.subjects[i];
    const float* window = m.batch_out.data() + static_cast<size_t>(b) * T * m.features;
    ++m.window_stamp;
    auto decode_at = [&](int position, int64_t frame, double* angles_out) {
      DecodeFrame(m.representation, m.layout, window + static_cast<size_t>(position) * m.features,
                  m.Slot(s.angles, frame, m.na), angles_out);
    };
    // rot6d: position `position` as orthonormal 6D per joint, made once per window.
    auto unit_6d = [&](int position) {
      const int nj = m.layout.num_joints();
      double* unit = m.sample_6d.data() + static_cast<size_t>(position) * 6 * nj;
      if (m.sample_ready[position] == m.window_stamp) return static_cast<const double*>(unit);
      const float* features = window + static_cast<size_t>(position) * m.features;
      for (int j = 0; j < nj; ++j) {
        Rot6d r6;
        for (int k = 0; k < 6; ++k) r6[k] = features[6 * j + k];
        const Rot6d u = Rot6dFromMatrix(MatrixFromRot6d(r6));
        for (int k = 0; k < 6; ++k) unit[6 * j + k] = u[k];
      }
      m.sample_ready[position] = m.window_stamp;
      return static_cast<const double*>(unit);
    };
    // Frame `frame` from the sample that holds it. A sample stands for the time of its middle,
    // (q - 1) / 2 frames behind its newest whole frame at q whole frames per sample: the
    // frame's own time lies between two samples' (or past the newest, at L = 0), and its
    // output is read there, linearly, so the mean of q frames does not lag. At q = 1 this is
    // the sample. A rot6d model is read between the two samples' rotations, as 6D per joint
    // (width values, made orthonormal where `finish` turns them into Euler angles), so that
    // the ensemble below averages rotations, not Euler triples (two far-apart triples of
    // nearly one rotation near a gimbal lock would average to a third), and each emitted
    // frame is decoded once.
    auto read = [&](int64_t frame, double* out) {
      const double q = m.step;
      const int64_t back = s.count - 1 - frame;  // frames behind the newest
      const int behind = static_cast<int>(std::floor((static_cast<double>(back) + 0.5) / q));
      const int position = T - 1 - behind;
      const double rest = static_cast<double>(back) - behind * q;  // frames into the sample
      const double offset = ((q - 1) / 2.0 - rest) / q;  // in samples
      // Toward the next sample where there is one; else past this one, on the slope from the
      // one before.
      const bool forward = offset > 0 && position < T - 1;
      const int other = forward ? position + 1 : position - 1;
      const bool between = offset != 0.0 && other >= 0;
      const double w = forward ? offset : -offset;
      if (m.rot6d) {
        const double* from = unit_6d(position);
        if (!between) {
          std::copy_n(from, m.width, out);
          return;
        }
        const double* to = unit_6d(other);
        for (int k = 0; k < m.width; ++k) out[k] = from[k] + w * (to[k] - from[k]);
        return;
      }
      decode_at(position, frame, out);
      if (!between) return;
      decode_at(other, frame, m.neighbour.data());
      for (int a = 0; a < m.na; ++a) out[a] += w * WrapDeg(m.neighbour[a] - out[a]);
    };
    // The values `read` gave (or their weighted mean) as frame `frame`'s angles.
    auto finish = [&](int64_t frame, const double* values) {
      if (m.rot6d) {
        Rot6dToAngles(m.layout, values, m.Slot(s.angles, frame, m.na), m.decoded.data());
      } else {
        std::copy_n(values, m.na, m.decoded.data());
      }
    };
    if (m.config.ensemble) {
      // Frames g-L..g of the window ending at g = count-1 each get this window's prediction,
      // weighted by 1 + the frames the window holds after it: a window that saw more of a
      // frame's future knows it better (measured on 40 train files at scale 1: 15.80 mm and
      // 3.60 mm/frame^2 at L = 4 against 15.89 and 3.82 with equal weights).
      const int64_t g = s.count - 1;
      const int depth = L + 1;
      std::fill_n(s.sum.begin() + static_cast<size_t>(g % depth) * m.width, m.width, 0.0);
      s.votes[g % depth] = 0.0;
      for (int64_t f = std::max<int64_t>(0, g - L); f <= g; ++f) {
        read(f, m.read.data());
        const double weight = 1.0 + static_cast<double>(g - f);
        double* sum = s.sum.data() + static_cast<size_t>(f % depth) * m.width;
        for (int k = 0; k < m.width; ++k) sum[k] += weight * m.read[k];
        s.votes[f % depth] += weight;
      }
      if (!s.emit) continue;
      const int64_t e = s.emitted;
      const double* sum = s.sum.data() + static_cast<size_t>(e % depth) * m.width;
      for (int k = 0; k < m.width; ++k) m.read[k] = sum[k] / s.votes[e % depth];
      if (m.reach > 0) {
        // The blend: frames e - reach .. e + reach, those of this segment that exist so far
        // (an Euler model's angles the short way round from frame e's).
        const int r = m.reach;
        double total = m.blend_weight[0];
        for (int k = 0; k < m.width; ++k) m.blended[k] = total * m.read[k];
        auto add = [&](double w, const double* values) {
          if (m.rot6d) {
            for (int k = 0; k < m.width; ++k) m.blended[k] += w * values[k];
          } else {
            for (int k = 0; k < m.width; ++k)
              m.blended[k] += w * (m.read[k] + WrapDeg(values[k] - m.read[k]));
          }
          total += w;
        };
        for (int d = 1; d <= r; ++d) {
          const double w = m.blend_weight[d];
          if (e - d >= 0) add(w, s.before.data() + static_cast<size_t>((e - d) % r) * m.width);
          if (e + d <= g) {
            const int64_t slot = (e + d) % depth;
            for (int k = 0; k < m.width; ++k)
              m.next[k] = s.sum[static_cast<size_t>(slot) * m.width + k] / s.votes[slot];
            add(w, m.next.data());
          }
        }
        std::copy_n(m.read.data(), m.width, s.before.data() + static_cast<size_t>(e % r) * m.width);
        for (int k = 0; k < m.width; ++k) m.read[k] = m.blended[k] / total;
      }
      finish(e, m.read.data());
    } else {
      read(s.emitted, m.read.data());
      finish(s.emitted, m.read.data());
    }
    m.Emit(s, m.decoded.data(), outputs[i]);
  }
}

}  // namespace mocap
