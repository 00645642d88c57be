#include "service/sources/openpose_source.h"

#include <spdlog/spdlog.h>

#include "ik/input_error.h"
#include "service/clock.h"
#include "service/config_reader.h"

namespace mocap {

OpenPoseSource::OpenPoseSource(const OpenPoseInputConfig& config, const Rig& rig,
                               const KeypointLayout& layout)
    : config_(config), rig_(rig) {
  try {
    folders_ = std::make_unique<OpenPoseFolders>(config.dir, rig, layout);
  } catch (const InputError& e) {
    throw WithFieldName(e, "input.openpose.dir");
  }
}

void OpenPoseSource::Run(const SourceContext& ctx) {
  const std::vector<int64_t>& frames = folders_->frame_numbers();
  if (frames.empty()) return;
  const int64_t period_ns = static_cast<int64_t>(kNsPerS / config_.fps);
  const int64_t start_mono = MonotonicNs();
  const int64_t start_real = RealtimeNs();
  for (int64_t frame_number : frames) {
    const int64_t offset = (frame_number - frames.front()) * period_ns;
    if (config_.realtime && !ctx.SleepUntil(start_mono + offset)) return;
    for (int c = 0; c < folders_->num_cameras(); ++c) {
      if (ctx.stopped()) return;
      if (!folders_->Has(c, frame_number)) continue;
      std::unique_ptr<InputEvent> event = ctx.pool->Acquire();
      try {
        if (!folders_->Read(c, frame_number, &event->camera)) continue;
      } catch (const InputError& e) {
        spdlog::warn("{}", e.what());
        ctx.stats->malformed.fetch_add(1);
        ctx.pool->Release(std::move(event));
        continue;
      }
      event->kind = InputEvent::Kind::kCamera;
      event->camera.capture_time_ns = start_real + offset;
      if (config_.realtime) {
        ctx.PushNow(std::move(event));
      } else {
        // Offline takes: the frame's own time is the clock, so assembly never times out early.
        event->received_ns = MonotonicNs();
        event->arrival_ns = event->camera.arrival_time_ns = start_mono + offset;
        ctx.Push(std::move(event));
      }
    }
  }
}

}  // namespace mocap
