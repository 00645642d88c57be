#include "service/sources/replay_source.h"

#include <google/protobuf/util/message_differencer.h>
#include <spdlog/spdlog.h>

#include "capture/keypoint_message.h"
#include "ik/input_error.h"
#include "service/clock.h"
#include "service/output/recorder.h"
#include "session.pb.h"

namespace mocap {

SessionSetup ReadSessionSetup(const std::string& path) {
  SessionReader reader(path);
  SessionSetup setup;
  setup.header = reader.header();
  pb::SessionRecord record;
  // The config record comes right after the header in files mocapd writes.
  if (reader.Next(&record) && record.has_output() && record.output().type() == kConfigRecordType)
    setup.config_yaml = record.output().data();
  return setup;
}

ReplayVerifier::ReplayVerifier(std::vector<std::string> files)
    : files_(std::move(files)),
      record_(std::make_unique<pb::SessionRecord>()),
      scratch_(std::make_unique<pb::Frame>()) {}

ReplayVerifier::~ReplayVerifier() = default;

bool ReplayVerifier::NextRecorded(std::string* bytes) {
  for (;;) {
    if (!reader_) {
      if (file_ >= files_.size()) return false;
      reader_ = std::make_unique<SessionReader>(files_[file_++]);
    }
    try {
      while (reader_->Next(record_.get())) {
        if (record_->has_output() && record_->output().type() == kOutputFrameType) {
          *bytes = record_->output().data();
          return true;
        }
      }
    } catch (const InputError& e) {
      error_ = e.what();
      file_ = files_.size();
    }
    reader_.reset();
  }
}

void ReplayVerifier::Check(const pb::Frame& frame) {
  CanonicalFrameBytes(frame, scratch_.get(), &produced_);
  if (!NextRecorded(&recorded_)) {
    ++extra_;
    return;
  }
  ++compared_;
  if (produced_ == recorded_) {
    ++matched_;
  } else {
    if (mismatched_ == 0) {
      first_mismatch_sequence_ = frame.sequence();
      pb::Frame recorded;
      recorded.ParseFromString(recorded_);
      google::protobuf::util::MessageDifferencer differ;
      differ.ReportDifferencesToString(&first_difference_);
      CanonicalFrameBytes(frame, scratch_.get(), &produced_);
      scratch_->ParseFromString(produced_);
      if (differ.Compare(recorded, *scratch_)) {
        size_t at = 0;
        while (at < recorded_.size() && at < produced_.size() && recorded_[at] == produced_[at])
          ++at;
        first_difference_ = "same fields, different bytes (" + std::to_string(recorded_.size()) +
                            " vs " + std::to_string(produced_.size()) +
                            " bytes, first difference at byte " + std::to_string(at) + ")\n";
      }
      if (first_difference_.size() > 2000) first_difference_.resize(2000);
    }
    ++mismatched_;
  }
}

void ReplayVerifier::Finish() {
  while (NextRecorded(&recorded_)) ++missing_;
}

ReplaySource::ReplaySource(const ReplayInputConfig& config, const Rig& rig,
                           const KeypointLayout& layout, double fps)
    : config_(config), rig_(rig), layout_(layout), fps_(fps) {}

void ReplaySource::Run(const SourceContext& ctx) {
  DecoderOptions options;
  options.log_sink = [](const std::string& line) { spdlog::warn("replay input: {}", line); };
  Keypoints2DDecoder decoder(rig_, layout_, options);
  pb::SessionRecord record;
  bool first = true;
  int64_t first_arrival = 0, start_mono = 0, loop_offset = 0;
  int64_t recorded_first = 0, recorded_last = 0;
  do {
    for (const std::string& path : config_.files) {
      SessionReader reader(path);
      while (!ctx.stopped() && reader.Next(&record)) {
        if (!record.has_input()) continue;
        const int64_t recorded = record.input().arrival_time_ns();
        const int64_t arrival = recorded + loop_offset;
        if (first) {
          first = false;
          first_arrival = arrival;
          recorded_first = recorded;
          start_mono = MonotonicNs();
        }
        if (loop_offset == 0) recorded_last = recorded;
        std::unique_ptr<InputEvent> event = ctx.pool->Acquire();
        if (!decoder.FromMessage(record.input().keypoints(), arrival, &event->camera)) {
          ctx.stats->invalid.fetch_add(1);
          ctx.pool->Release(std::move(event));
          continue;
        }
        if (!config_.fast) {
          const double offset = static_cast<double>(arrival - first_arrival) / config_.speed;
          if (!ctx.SleepUntil(start_mono + static_cast<int64_t>(offset))) return;
        }
        event->kind = InputEvent::Kind::kCamera;
        event->arrival_ns = arrival;
        event->received_ns = MonotonicNs();
        event->camera.arrival_time_ns = arrival;
        ctx.Push(std::move(event));
      }
      if (reader.truncated()) spdlog::warn("{}", reader.warning());
      if (ctx.stopped()) return;
    }
    // A looped replay continues the clock past the end, one frame period later.
    loop_offset += recorded_last - recorded_first + static_cast<int64_t>(kNsPerS / fps_);
  } while (config_.loop && !ctx.stopped());
}

}  // namespace mocap
