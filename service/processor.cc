#include "service/processor.h"

#include "ik/input_error.h"
#include "service/clock.h"

namespace mocap {

Processor::Processor(const ProcessorSetup& setup, PipelineStatsCollector* stats,
                     FrameSource acquire, FrameSink emit)
    : setup_(setup),
      stats_(stats),
      acquire_(std::move(acquire)),
      emit_(std::move(emit)),
      filter_(MakePoseFilter(setup.filter, *setup.skeleton, setup.fps)),
      filter_name_(filter_->name()),
      encoder_(*setup.skeleton, setup.unit_m, setup.wire_from_world),
      filtered_(setup.skeleton->num_channels()),
      ring_(filter_->lookahead() + 2) {}

void Processor::Process(const InputEvent& event, int64_t clock_ns) {
  switch (event.kind) {
    case InputEvent::Kind::kPose: {
      MOCAP_CHECK(static_cast<int>(event.channels.size()) == setup_.skeleton->num_channels());
      stats_->sets.fetch_add(1);
      Meta meta;
      meta.frame_number = event.frame_number;
      meta.capture_time_ns = event.capture_time_ns;
      meta.first_received_ns = meta.last_received_ns = event.received_ns;
      meta.ready_ns = MonotonicNs();
      PushPose(meta, event.channels.data());
      break;
    }
  }
}

void Processor::Tick(int64_t) {}

void Processor::Flush(int64_t) {
  bool valid;
  while (filter_->Flush(filtered_.data(), &valid)) EmitFiltered(filtered_.data(), valid, 0);
}

void Processor::PushPose(const Meta& meta, const double* channels) {
  MOCAP_CHECK(ring_size_ < ring_.size());
  ring_[(ring_head_ + ring_size_) % ring_.size()] = meta;
  ++ring_size_;
  const int64_t start = MonotonicNs();
  bool valid;
  const bool ready = filter_->Push(channels, meta.valid, filtered_.data(), &valid);
  const int64_t filter_ns = MonotonicNs() - start;
  if (ready) EmitFiltered(filtered_.data(), valid, filter_ns);
}

void Processor::EmitFiltered(const double* channels, bool valid, int64_t filter_ns) {
  MOCAP_CHECK(ring_size_ > 0);
  const Meta meta = ring_[ring_head_];
  ring_head_ = (ring_head_ + 1) % ring_.size();
  --ring_size_;

  std::unique_ptr<OutputFrame> out = acquire_();
  pb::Frame& frame = out->frame;
  frame.set_sequence(++sequence_);
  frame.set_frame_number(meta.frame_number);
  frame.set_capture_time_ns(meta.capture_time_ns);
  frame.set_publish_time_ns(0);
  frame.set_instance_id(setup_.instance_id);
  if (frame.subjects_size() != 1) {
    frame.clear_subjects();
    frame.add_subjects();
  }
  pb::SubjectPose* pose = frame.mutable_subjects(0);
  pose->set_subject(setup_.subject);
  encoder_.Encode(channels, pose);
  pose->set_tracking(valid ? pb::TRACKING_OK : pb::TRACKING_LOST);
  pose->set_views(meta.views);
  pose->set_reprojection_error_px(meta.reprojection_error_px);
  pose->set_ik_cost(meta.ik_cost);
  pose->set_skeleton_revision(skeleton_revision_);
  auto* confidence = pose->mutable_joint_confidence();
  const int n = setup_.skeleton->num_joints();
  confidence->Resize(n, valid ? 1.0f : 0.0f);
  for (int j = 0; j < n; ++j) confidence->Set(j, valid ? 1.0f : 0.0f);

  const int64_t now = MonotonicNs();
  pb::StageLatency* latency = frame.mutable_latency();
  latency->set_assembly_ns(meta.assembly_ns);
  latency->set_triangulate_ns(meta.triangulate_ns);
  latency->set_ik_ns(meta.ik_ns);
  latency->set_filter_ns(filter_ns);
  latency->set_lookahead_ns(std::max<int64_t>(0, now - meta.ready_ns - filter_ns));
  latency->set_queue_ns(0);
  latency->set_pipeline_ns(0);
  out->last_arrival_ns = meta.last_received_ns;
  emit_(std::move(out));
}

}  // namespace mocap
