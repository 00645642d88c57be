#include "service/sources/source.h"

#include <algorithm>
#include <thread>

#include "ik/input_error.h"
#include "service/clock.h"

namespace mocap {

void SourceContext::Push(std::unique_ptr<InputEvent> event) const {
  if (auto dropped = queue->Push(std::move(event))) {
    if (*dropped) {
      // A closed queue hands the event back too; only a full one counts as a drop.
      if (!queue->closed()) stats->input_queue_drops.fetch_add(1);
      pool->Release(std::move(*dropped));
    }
  }
}

void SourceContext::PushNow(std::unique_ptr<InputEvent> event) const {
  auto stamp = [](std::unique_ptr<InputEvent>& e) {
    e->arrival_ns = e->received_ns = MonotonicNs();
    e->camera.arrival_time_ns = e->arrival_ns;
  };
  if (auto dropped = queue->Push(std::move(event), stamp)) {
    if (*dropped) {
      if (!queue->closed()) stats->input_queue_drops.fetch_add(1);
      pool->Release(std::move(*dropped));
    }
  }
}

bool SourceContext::SleepUntil(int64_t deadline_ns) const {
  for (;;) {
    if (stopped()) return false;
    const int64_t left = deadline_ns - MonotonicNs();
    if (left <= 0) return true;
    std::this_thread::sleep_for(std::chrono::nanoseconds(std::min<int64_t>(left, 20 * kNsPerMs)));
  }
}

BvhSource::BvhSource(const BvhInputConfig& config, const Skeleton& skeleton,
                     std::vector<double> values, double frame_time_s, int num_frames)
    : config_(config),
      num_channels_(skeleton.num_channels()),
      values_(std::move(values)),
      frame_time_s_(frame_time_s),
      num_frames_(num_frames) {
  MOCAP_CHECK(num_frames_ > 0);  // ReadBvhClip refuses a clip without frames
}

void BvhSource::Run(const SourceContext& ctx) {
  const int64_t start_mono = MonotonicNs();
  const int64_t start_real = RealtimeNs();
  const double period_ns = kNsPerS / fps();  // the stream's: the clip's sped up
  for (int64_t i = 0;; ++i) {
    if (!config_.loop && i >= num_frames_) return;
    const int64_t offset_ns = static_cast<int64_t>(i * period_ns);
    if (config_.realtime && !ctx.SleepUntil(start_mono + offset_ns)) return;
    if (ctx.stopped()) return;
    std::unique_ptr<InputEvent> event = ctx.pool->Acquire();
    event->kind = InputEvent::Kind::kPose;
    event->frame_number = i;
    event->capture_time_ns = start_real + offset_ns;
    const double* frame = values_.data() + static_cast<size_t>(i % num_frames_) * num_channels_;
    event->channels.assign(frame, frame + num_channels_);
    if (config_.realtime) {
      ctx.PushNow(std::move(event));
    } else {
      event->arrival_ns = event->received_ns = MonotonicNs();
      ctx.Push(std::move(event));
    }
  }
}

}  // namespace mocap
