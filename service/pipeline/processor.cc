#include "service/pipeline/processor.h"

#include <cmath>
#include <limits>

#include "capture/triangulation.h"
#include "ik/input_error.h"
#include "service/clock.h"
#include "service/pipeline/ik_stage.h"

namespace mocap {

Processor::Processor(const ProcessorSetup& setup, PipelineStatsCollector* stats,
                     FrameSource acquire, FrameSink emit)
    : setup_(setup),
      stats_(stats),
      acquire_(std::move(acquire)),
      emit_(std::move(emit)),
      filter_(std::make_unique<PoseFilter>(setup.filter, *setup.skeleton, setup.fps)),
      filter_name_(filter_->name()),
      encoder_(*setup.skeleton, setup.unit_m, setup.wire_from_world),
      filtered_(setup.skeleton->num_channels()),
      ring_(filter_->lookahead() + 2) {
  const Skeleton& skeleton = *setup.skeleton;
  for (Meta& m : ring_) m.joint_confidence.assign(skeleton.num_joints(), 1.0f);
  channels_.assign(skeleton.num_channels(), 0.0);
  if (setup.rig == nullptr) return;

  MOCAP_CHECK(setup.keypoint_map != nullptr && setup.keypoint_map->layout != nullptr);
  const KeypointMap& map = *setup.keypoint_map;
  FrameAssemblerConfig assembly;
  assembly.num_cameras = setup.rig->size();
  assembly.mode =
      setup.assembly == "timestamp" ? AssemblyMode::kTimestamp : AssemblyMode::kFrameNumber;
  assembly.frame_period_ns = static_cast<int64_t>(std::llround(kNsPerS / setup.fps));
  assembly.timeout_ns =
      static_cast<int64_t>(std::llround(setup.assembly_timeout_frames * kNsPerS / setup.fps));
  assembly.adaptive_timeout = setup.assembly_adaptive_timeout;
  assembly.min_timeout_ns = static_cast<int64_t>(std::llround(setup.assembly_min_timeout_ms * 1e6));
  assembly.max_pending = setup.assembly_max_pending;
  assembler_ = std::make_unique<FrameAssembler>(assembly);
  TriangulatorConfig triangulation;
  triangulation.min_confidence = setup.triangulation.min_confidence;
  triangulation.max_reprojection_error_px = setup.triangulation.max_reprojection_error_px;
  triangulation.min_views = setup.triangulation.min_views;
  triangulator_ = std::make_unique<Triangulator>(*setup.rig, *map.layout, triangulation);
  ik_ = std::make_unique<IkStage>(skeleton, map, setup.ik, setup.rest_channels);
  const int num_keypoints = map.layout->size();
  keypoints_m_.assign(num_keypoints, Eigen::Vector3d::Zero());
  weights_.assign(num_keypoints, 0.0);
  // A joint's confidence: the mean confidence of the keypoints that pin its subtree down (they
  // are what its rotation was solved from).
  joint_keypoints_.assign(skeleton.num_joints(), {});
  for (int k = 0; k < num_keypoints; ++k) {
    if (!map.bindings[k].bound()) continue;
    ++bound_keypoints_;
    for (int j = map.bindings[k].joint; j >= 0; j = skeleton.parent(j))
      joint_keypoints_[j].push_back(k);
  }
}

Processor::~Processor() = default;

std::optional<int64_t> Processor::NextDeadline() const {
  return assembler_ ? assembler_->NextDeadline() : std::nullopt;
}

Processor::Meta& Processor::NextMeta() {
  MOCAP_CHECK(ring_size_ < ring_.size());
  Meta& meta = ring_[(ring_head_ + ring_size_) % ring_.size()];
  return meta;
}

void Processor::Process(const InputEvent& event, int64_t clock_ns) {
  switch (event.kind) {
    case InputEvent::Kind::kPose: {
      MOCAP_CHECK(static_cast<int>(event.channels.size()) == setup_.skeleton->num_channels());
      stats_->sets.fetch_add(1);
      Meta& meta = NextMeta();
      meta.frame_number = event.frame_number;
      meta.capture_time_ns = event.capture_time_ns;
      meta.last_received_ns = event.received_ns;
      meta.ready_ns = MonotonicNs();
      meta.assembly_ns = meta.triangulate_ns = meta.ik_ns = 0;
      meta.views = 0;
      meta.reprojection_error_px = meta.ik_cost = 0;
      meta.tracking = pb::TRACKING_OK;
      std::fill(meta.joint_confidence.begin(), meta.joint_confidence.end(), 1.0f);
      PushPose(meta, event.channels.data(), /*reset=*/false);
      break;
    }
    case InputEvent::Kind::kCamera: {
      MOCAP_CHECK(assembler_ != nullptr);
      // Sets whose time is up go out before this frame can join them: what decides is the
      // clock, not when the processing thread got round to it.
      received_minus_clock_ns_ = event.received_ns - event.arrival_ns;
      DrainAssembler(clock_ns);
      const PushResult result = assembler_->Push(event.camera, clock_ns);
      if (result == PushResult::kAccepted || result == PushResult::kOutOfOrder) {
        stats_->camera_frames.fetch_add(1);
        stats_->CameraFrame(event.camera.camera, event.received_ns);
      }
      DrainAssembler(clock_ns);
      break;
    }
  }
}

void Processor::Tick(int64_t clock_ns) {
  if (assembler_) DrainAssembler(clock_ns);
}

void Processor::Flush() {
  if (assembler_) {
    while (assembler_->Flush(&set_)) ProcessSet(set_, std::numeric_limits<int64_t>::max());
  }
  bool valid;
  int64_t index;
  while (filter_->Flush(filtered_.data(), &valid, &index))
    EmitFiltered(filtered_.data(), valid, index, 0);
}

void Processor::DrainAssembler(int64_t clock_ns) {
  while (assembler_->Pop(clock_ns, &set_)) ProcessSet(set_, clock_ns);
  // Assembler counters -> stats (deltas, so the stats stay cumulative across threads).
  const AssemblerStats& a = assembler_->stats();
  stats_->late_frames.fetch_add(a.late - assembler_seen_.late);
  stats_->incomplete_sets.fetch_add(a.sets_partial - assembler_seen_.sets_partial);
  stats_->invalid.fetch_add(a.invalid - assembler_seen_.invalid);
  assembler_seen_.late = a.late;
  assembler_seen_.sets_partial = a.sets_partial;
  assembler_seen_.invalid = a.invalid;
}

void Processor::ProcessSet(const FrameSet& set, int64_t clock_ns) {
  stats_->sets.fetch_add(1);
  const int64_t start = MonotonicNs();
  triangulator_->Triangulate(set, &points_);
  const int64_t triangulated = MonotonicNs();
  double reprojection_sum = 0;
  int valid_points = 0;
  for (size_t k = 0; k < points_.keypoints.size(); ++k) {
    const Keypoint3D& p = points_.keypoints[k];
    if (p.valid()) {
      keypoints_m_[k] = p.position_m;
      weights_[k] = p.confidence;
      reprojection_sum += p.reprojection_error_px;
      ++valid_points;
    } else {
      keypoints_m_[k].setConstant(std::numeric_limits<double>::quiet_NaN());
      weights_[k] = 0.0;
    }
  }
  const IkStageResult ik = ik_->Solve(keypoints_m_, weights_, channels_);
  const int64_t solved = MonotonicNs();
  if (!ik.ok) stats_->ik_failures.fetch_add(1);
  for (int c = 0; c < set.num_cameras(); ++c)
    if (set.present[c]) stats_->CameraUsed(c);

  Meta& meta = NextMeta();
  meta.frame_number = set.frame_number;
  meta.capture_time_ns = set.capture_time_ns;
  int64_t last_arrival = std::numeric_limits<int64_t>::min();
  for (int c = 0; c < set.num_cameras(); ++c)
    if (set.present[c]) last_arrival = std::max(last_arrival, set.views[c].arrival_time_ns);
  // Views carry the pipeline clock (live: the monotonic receive time, offset 0; replay: the
  // recorded time, offset by how far this process is from it).
  meta.last_received_ns = set.num_present > 0 ? last_arrival + received_minus_clock_ns_ : solved;
  meta.ready_ns = solved;
  meta.assembly_ns =
      clock_ns == std::numeric_limits<int64_t>::max() ? 0 : clock_ns - set.first_arrival_ns;
  meta.triangulate_ns = triangulated - start;
  meta.ik_ns = solved - triangulated;
  meta.views = static_cast<uint32_t>(set.num_present);
  meta.reprojection_error_px =
      valid_points ? static_cast<float>(reprojection_sum / valid_points) : 0.0f;
  meta.ik_cost = static_cast<float>(ik.cost);
  if (!ik.ok) {
    meta.tracking = pb::TRACKING_LOST;
  } else if (ik.initialised || !tracking_) {
    meta.tracking = pb::TRACKING_INITIALIZING;
  } else if (ik.partial || !set.complete() || valid_points < bound_keypoints_) {
    meta.tracking = pb::TRACKING_DEGRADED;
  } else {
    meta.tracking = pb::TRACKING_OK;
  }
  tracking_ = ik.ok;
  // The keypoints' confidence, times the solver's: low where only its prior held the joint.
  const Span<const double> ik_confidence = ik_->joint_confidence();
  for (size_t j = 0; j < joint_keypoints_.size(); ++j) {
    float sum = 0;
    for (int k : joint_keypoints_[j]) sum += points_.keypoints[k].confidence;
    const int n = static_cast<int>(joint_keypoints_[j].size());
    const int parent = setup_.skeleton->parent(static_cast<int>(j));
    meta.joint_confidence[j] = !ik.ok        ? 0.0f
                               : n > 0       ? sum / n
                               : parent >= 0 ? meta.joint_confidence[parent]
                                             : 0.0f;
  }
  for (size_t j = 0; j < joint_keypoints_.size(); ++j)
    meta.joint_confidence[j] *= static_cast<float>(ik_confidence[j]);
  if (valid_points > 0) stats_->AddSolve(meta.reprojection_error_px, ik.cost);
  // Re-acquired after tracking was lost: the filter starts a new segment (no blending across).
  PushPose(meta, channels_.data(), ik.ok && ik.initialised && inputs_ > 0);
}

void Processor::PushPose(const Meta& meta, const double* channels, bool reset) {
  bool valid;
  int64_t index;
  if (reset) {
    // Regained: the frames the filter still holds (the lost stretch) come out before the new
    // segment starts, so that no frame goes missing from the stream. Their metadata sits
    // before this frame's in the ring, which keeps its place.
    const int64_t start = MonotonicNs();
    while (filter_->Flush(filtered_.data(), &valid, &index))
      EmitFiltered(filtered_.data(), valid, index, MonotonicNs() - start);
  }
  ++ring_size_;
  ++inputs_;
  const int64_t start = MonotonicNs();
  const bool ready = filter_->Push(channels, meta.tracking != pb::TRACKING_LOST, reset,
                                   filtered_.data(), &valid, &index);
  const int64_t filter_ns = MonotonicNs() - start;
  if (ready) EmitFiltered(filtered_.data(), valid, index, filter_ns);
  // The filter holds the newest `waiting` frames; older metadata belongs to frames a reset
  // discarded.
  while (ring_size_ > static_cast<size_t>(filter_->waiting())) {
    ring_head_ = (ring_head_ + 1) % ring_.size();
    --ring_size_;
    ++ring_head_index_;
    ++filter_dropped_;
  }
}

void Processor::EmitFiltered(const double* channels, bool valid, int64_t index, int64_t filter_ns) {
  // Frames a filter reset discarded never come out: their metadata goes too.
  while (ring_size_ > 0 && ring_head_index_ < index) {
    ring_head_ = (ring_head_ + 1) % ring_.size();
    --ring_size_;
    ++ring_head_index_;
    ++filter_dropped_;
  }
  MOCAP_CHECK(ring_size_ > 0 && ring_head_index_ == index);
  const Meta& meta = ring_[ring_head_];
  ring_head_ = (ring_head_ + 1) % ring_.size();
  --ring_size_;
  ++ring_head_index_;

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
  pose->set_tracking(valid ? meta.tracking : pb::TRACKING_LOST);
  pose->set_views(meta.views);
  pose->set_reprojection_error_px(meta.reprojection_error_px);
  pose->set_ik_cost(meta.ik_cost);
  pose->set_skeleton_revision(skeleton_revision_);
  auto* confidence = pose->mutable_joint_confidence();
  const int n = setup_.skeleton->num_joints();
  confidence->Resize(n, 0.0f);
  for (int j = 0; j < n; ++j) confidence->Set(j, valid ? meta.joint_confidence[j] : 0.0f);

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
