#include "service/sources/synthetic_source.h"

#include <algorithm>

#include <spdlog/spdlog.h>

#include "capture/keypoint_message.h"
#include "mocap.pb.h"
#include "service/clock.h"
#include "service/config_reader.h"
#include "service/output/recorder.h"

namespace mocap {

SyntheticRigConfig MakeSyntheticRigConfig(const SyntheticInputConfig& c, int64_t start_time_ns) {
  SyntheticRigConfig rig;
  rig.ring.num_cameras = c.cameras;
  rig.noise = c.realistic;
  rig.noise.detector = c.detector;
  rig.noise.noise_scale = c.noise_scale;
  rig.noise.pixel_sigma_px = c.noise_px;
  rig.noise.dropout_prob = c.dropout;
  rig.noise.swap_prob = c.swap_probability;
  rig.noise.spike_rate = c.spike_rate;
  rig.noise.frame_drop_prob = c.camera_drop;
  rig.noise.latency_ms = c.latency_ms;
  rig.noise.jitter_ms = c.jitter_ms;
  rig.seed = c.seed;
  rig.loop = c.loop;
  rig.people.ghost_rate = c.ghost_rate;
  if (!c.performers.empty()) {
    rig.people.body_scales.push_back(1.0);
    for (const SyntheticInputConfig::Performer& p : c.performers)
      rig.people.body_scales.push_back(p.body_scale);
  }
  rig.start_time_ns = start_time_ns;
  return rig;
}

std::unique_ptr<SyntheticRig> MakeSyntheticRig(const SyntheticInputConfig& c,
                                               const std::string& keypoint_map_path,
                                               int64_t start_time_ns) {
  std::optional<SynthMotion> distractor;
  if (!c.distractor_clip.empty())
    distractor = LoadSynthMotion(c.distractor_clip, keypoint_map_path);
  std::vector<SynthMotion> performers;
  performers.push_back(LoadSynthMotion(c.clip, keypoint_map_path));
  for (size_t i = 0; i < c.performers.size(); ++i) {
    performers.push_back(WithField("input.synthetic.performers[" + std::to_string(i) + "].clip",
                                   [&] { return LoadSynthMotion(c.performers[i].clip, keypoint_map_path); }));
  }
  return std::make_unique<SyntheticRig>(std::move(performers), std::move(distractor),
                                        MakeSyntheticRigConfig(c, start_time_ns));
}

// Views of consecutive frames can arrive interleaved (jitter longer than a frame period): they
// wait in a heap ordered by simulated arrival until no later frame can come before them.
struct SyntheticSource::Stream {
  struct Later {
    bool operator()(const std::unique_ptr<InputEvent>& a,
                    const std::unique_ptr<InputEvent>& b) const {
      return a->camera.arrival_time_ns > b->camera.arrival_time_ns;
    }
  };
  Stream(const SyntheticRig& rig, const DecoderOptions& options)
      : decoder(rig.rig(), rig.layout(), options) {}
  std::priority_queue<std::unique_ptr<InputEvent>, std::vector<std::unique_ptr<InputEvent>>, Later>
      pending;
  Keypoints2DDecoder decoder;
  pb::Keypoints2D message;
  SynthFrame frame;
  bool started = false, more = false;
  int64_t first_capture_ns = 0;  // the rig clock's origin: frame 0's capture
  int64_t frames = 0;
};

SyntheticSource::SyntheticSource(const SyntheticInputConfig& config,
                                 std::unique_ptr<SyntheticRig> rig)
    : config_(config), rig_(std::move(rig)) {}

SyntheticSource::~SyntheticSource() = default;

std::unique_ptr<InputEvent> SyntheticSource::NextView(InputPool* pool,
                                                      PipelineStatsCollector* stats,
                                                      Recorder* recorder) {
  if (!stream_) {
    DecoderOptions options;
    options.log_sink = [](const std::string& line) { spdlog::warn("synthetic input: {}", line); };
    stream_ = std::make_unique<Stream>(*rig_, options);
  }
  Stream& s = *stream_;
  if (!s.started) {
    s.more = rig_->Next(&s.frame);
    s.first_capture_ns = s.frame.capture_time_ns;
    s.started = true;
  }
  // Generate frames until the earliest pending view is due before the next frame's capture.
  while (s.more && (s.pending.empty() ||
                    s.pending.top()->camera.arrival_time_ns >= s.frame.capture_time_ns)) {
    if (config_.max_frames > 0 && s.frames >= config_.max_frames) {
      s.more = false;
      break;
    }
    if (recorder)
      recorder->RecordTruth(s.frame.frame_number, s.frame.capture_time_ns, s.frame.channels,
                            s.frame.keypoints_m);
    for (size_t c = 0; c < s.frame.views.size(); ++c) {
      if (!s.frame.delivered[c]) continue;
      std::unique_ptr<InputEvent> event = pool->Acquire();
      event->kind = InputEvent::Kind::kCamera;
      // Through the detector message, as a real detector's frame would come: the pipeline
      // sees what a recording of it holds, bit for bit.
      ToMessage(s.frame.views[c], rig_->rig(), &s.message);
      if (!s.decoder.FromMessage(s.message, s.frame.views[c].arrival_time_ns, &event->camera)) {
        stats->invalid.fetch_add(1);
        pool->Release(std::move(event));
        continue;
      }
      s.pending.push(std::move(event));
    }
    ++s.frames;
    s.more = rig_->Next(&s.frame);
  }
  if (s.pending.empty()) return nullptr;  // the clip ended
  std::unique_ptr<InputEvent> event =
      std::move(const_cast<std::unique_ptr<InputEvent>&>(s.pending.top()));
  s.pending.pop();
  return event;
}

void SyntheticSource::Run(const SourceContext& ctx) {
  const int64_t start_mono = MonotonicNs();
  while (!ctx.stopped()) {
    std::unique_ptr<InputEvent> event = NextView(ctx.pool, ctx.stats, ctx.recorder);
    if (!event) return;  // the clip ended
    const int64_t start_sim = stream_->first_capture_ns;
    const int64_t sim_arrival = event->camera.arrival_time_ns;
    if (config_.realtime) {
      // At `speed` the rig runs that much faster: its clock, capture times included, is scaled.
      const int64_t offset =
          static_cast<int64_t>(static_cast<double>(sim_arrival - start_sim) / config_.speed);
      event->camera.capture_time_ns =
          start_sim +
          static_cast<int64_t>(static_cast<double>(event->camera.capture_time_ns - start_sim) /
                               config_.speed);
      if (!ctx.SleepUntil(start_mono + offset)) return;
      ctx.PushNow(std::move(event));
    } else {
      // The simulated arrival is the pipeline clock: assembly times out as it would live.
      event->arrival_ns = sim_arrival;
      event->received_ns = MonotonicNs();
      event->camera.arrival_time_ns = event->arrival_ns;
      ctx.Push(std::move(event));
    }
  }
}

}  // namespace mocap
