#include "service/pipeline/processor.h"

#include <cmath>
#include <limits>
#include <thread>

#include "capture/people_tracker.h"
#include "capture/triangulation.h"
#include "ik/input_error.h"
#include "service/clock.h"
#include "service/pipeline/ik_stage.h"

namespace mocap {
namespace {

constexpr int64_t kNoClock = std::numeric_limits<int64_t>::max();

// "subject_2" before "subject_10": shorter names first, then by character.
bool NaturalLess(const std::string& a, const std::string& b) {
  return a.size() != b.size() ? a.size() < b.size() : a < b;
}

}  // namespace

Processor::Processor(const ProcessorSetup& setup, PipelineStatsCollector* stats,
                     FrameSource acquire, FrameSink emit)
    : setup_(setup), stats_(stats), acquire_(std::move(acquire)), emit_(std::move(emit)) {
  const Skeleton& skeleton = *setup.skeleton;
  const bool people = setup.rig != nullptr && setup.tracking.max_subjects > 1;
  sink_ = [this](const SubjectFrameMeta& meta, const double* channels, bool valid,
                 int64_t filter_ns) { AddPose(*sink_track_, meta, channels, valid, filter_ns); };
  if (people) {
    // Each subject's filter is built when it appears: this one checks the configuration now.
    const PoseFilter probe(setup.filter, skeleton, setup.fps);
    filter_name_ = probe.name();
    lookahead_ = probe.lookahead();
    std::vector<std::string> bones = setup.humanoid_bones;
    bones.resize(skeleton.num_joints());
    skeleton_def_ = SkeletonDefFromSkeleton(skeleton, "", setup.unit_m, bones);
    bone_fit_plan_ = BoneFitPlan::ForFps(setup.fps);
  } else {
    single_ = std::make_unique<SubjectTrack>(setup_, setup_.subject, setup.rig != nullptr);
    filter_name_ = single_->filter().name();
    lookahead_ = single_->filter().lookahead();
  }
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
  if (people) {
    people_ = std::make_unique<PeopleTracker>(triangulator_.get(), setup.fps, setup.tracking);
    const int threads = setup.subject_threads > 0
                            ? setup.subject_threads
                            : static_cast<int>(std::max(1u, std::thread::hardware_concurrency()));
    workers_ = std::make_unique<WorkerPool>(std::min(threads, setup.tracking.max_subjects));
  }
  const int num_keypoints = map.layout->size();
  track_keypoints_ = num_keypoints;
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

Processor::~Processor() {
  // Solves still running read the tracks and the set.
  while (workers_ && workers_->started()) workers_->Join();
}

std::optional<int64_t> Processor::NextDeadline() const {
  return assembler_ ? assembler_->NextDeadline() : std::nullopt;
}

std::string Processor::SubjectName(int id) const {
  return setup_.tracking.name_prefix + std::to_string(id);
}

Processor::Pending& Processor::BeginFrame(int64_t frame_number, int64_t capture_time_ns) {
  Pending p;
  p.index = next_index_++;
  if (spare_.empty()) {
    p.out = acquire_();
  } else {
    p.out = std::move(spare_.back());
    spare_.pop_back();
  }
  pb::Frame& frame = p.out->frame;
  frame.clear_subjects();
  frame.set_frame_number(frame_number);
  frame.set_capture_time_ns(capture_time_ns);
  frame.set_publish_time_ns(0);
  frame.set_instance_id(setup_.instance_id);
  p.out->skeletons.clear();
  p.out->events.clear();
  pending_.push_back(std::move(p));
  return pending_.back();
}

void Processor::Process(const InputEvent& event, int64_t clock_ns) {
  switch (event.kind) {
    case InputEvent::Kind::kPose: {
      MOCAP_CHECK(single_ != nullptr);
      MOCAP_CHECK(static_cast<int>(event.channels.size()) == setup_.skeleton->num_channels());
      stats_->sets.fetch_add(1);
      Pending& pending = BeginFrame(event.frame_number, event.capture_time_ns);
      SubjectFrameMeta& meta = single_->NextMeta();
      meta.index = pending.index;
      meta.frame_number = event.frame_number;
      meta.capture_time_ns = event.capture_time_ns;
      meta.last_received_ns = event.received_ns;
      meta.ready_ns = MonotonicNs();
      meta.assembly_ns = meta.triangulate_ns = meta.ik_ns = 0;
      meta.views = 0;
      meta.reprojection_error_px = meta.ik_cost = 0;
      meta.tracking = pb::TRACKING_OK;
      std::fill(meta.joint_confidence.begin(), meta.joint_confidence.end(), 1.0f);
      sink_track_ = single_.get();
      single_->Push(event.channels.data(), /*reset=*/false, sink_);
      Release(false);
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
  Settle();
}

void Processor::Settle() {
  if (!solves_pending_) return;
  solves_pending_ = false;
  workers_->Join();
  Pending& pending = pending_.back();
  MOCAP_CHECK(pending.index == solving_->index);
  for (SubjectTrack* track : solving_->tracks)
    if (track->solved(pending.index).skeleton_changed)
      pending.out->skeletons.push_back(track->solved(pending.index).definition);
  for (SubjectTrack* track : solving_->tracks) PushSolved(*track, pending.index);
  Release(false);
}

FrameSet& Processor::FreeSet() {
  return sets_[solving_ != nullptr && solving_->set == &sets_[0] ? 1 : 0];
}

void Processor::Flush() {
  if (assembler_) {
    for (FrameSet* set = &FreeSet(); assembler_->Flush(set); set = &FreeSet())
      ProcessSet(*set, kNoClock);
  }
  Settle();
  if (single_) {
    sink_track_ = single_.get();
    single_->Flush(sink_);
  }
  for (auto& [id, track] : subjects_) {
    sink_track_ = track.get();
    track->Flush(sink_);
  }
  Release(true);
}

void Processor::DrainAssembler(int64_t clock_ns) {
  for (FrameSet* set = &FreeSet(); assembler_->Pop(clock_ns, set); set = &FreeSet())
    ProcessSet(*set, clock_ns);
  // Assembler counters -> stats (deltas, so the stats stay cumulative across threads).
  const AssemblerStats& a = assembler_->stats();
  stats_->late_frames.fetch_add(a.late - assembler_seen_.late);
  stats_->incomplete_sets.fetch_add(a.sets_partial - assembler_seen_.sets_partial);
  stats_->invalid.fetch_add(a.invalid - assembler_seen_.invalid);
  stats_->duplicate_frames.fetch_add(a.duplicate - assembler_seen_.duplicate);
  stats_->overflow_frames.fetch_add(a.overflow - assembler_seen_.overflow);
  assembler_seen_.late = a.late;
  assembler_seen_.sets_partial = a.sets_partial;
  assembler_seen_.invalid = a.invalid;
  assembler_seen_.duplicate = a.duplicate;
  assembler_seen_.overflow = a.overflow;
}

void Processor::ProcessSet(const FrameSet& set, int64_t clock_ns) {
  stats_->sets.fetch_add(1);
  for (int c = 0; c < set.num_cameras(); ++c)
    if (set.present[c]) stats_->CameraUsed(c);
  if (people_) {
    ProcessPeople(set, clock_ns);
    return;
  }
  const int64_t start = MonotonicNs();
  triangulator_->Triangulate(set, &points_);
  const int64_t triangulated = MonotonicNs();
  const Pending& pending = BeginFrame(set.frame_number, set.capture_time_ns);
  Solve(*single_, &points_, set, clock_ns, start, triangulated, pending.index,
        received_minus_clock_ns_);
  PushSolved(*single_, pending.index);
  Release(false);
}

void Processor::ProcessPeople(const FrameSet& set, int64_t clock_ns) {
  const int64_t start = MonotonicNs();
  if (!subjects_.empty()) workers_->Wake();  // awake by the time the solves start
  // The last set's solves may still be running: this association runs beside them (it reads
  // none of what they write), then they are finished before anything else of this set.
  people_->Update(set);
  const int64_t associated = MonotonicNs();
  const int64_t index = next_index_;  // of the frame begun below
  // With overlap_sets this set's solves are queued behind the last set's, each subject's to
  // begin once its last one is done, so that no thread waits while the last of those runs
  // (not when a subject is lost and found again in one set: its track must go first).
  bool early = setup_.overlap_sets && workers_->threads() > 1 && solves_pending_;
  for (int id : people_->appeared()) early = early && subjects_.count(id) == 0;
  if (early) {
    AddAppeared(index);
    StartSolves(set, clock_ns, start, associated, index, /*early=*/true);
  }
  Settle();
  Pending& pending = BeginFrame(set.frame_number, set.capture_time_ns);
  MOCAP_CHECK(pending.index == index);
  pending.assembly_ns = clock_ns == kNoClock ? 0 : clock_ns - set.first_arrival_ns;
  pending.triangulate_ns = associated - start;
  pending.last_received_ns = LastReceivedNs(set, associated, received_minus_clock_ns_);
  pending.ready_ns = associated;
  OutputFrame& out = *pending.out;
  for (int id : people_->lost()) EndSubject(id);
  if (!early) AddAppeared(index);
  for (size_t i = 0; i < people_->appeared().size(); ++i) {
    const SubjectTrack& track = *subjects_.at(people_->appeared()[i]);
    out.skeletons.push_back(appeared_defs_[i]);
    pb::SubjectEvent& event = out.events.emplace_back();
    event.set_instance_id(setup_.instance_id);
    event.set_subject(track.name());
    event.set_kind(pb::SubjectEvent::APPEARED);
    event.set_frame_number(set.frame_number);
  }
  if (early) {
    solving_ = &batches_[index & 1];
    solves_pending_ = true;
  } else {
    StartSolves(set, clock_ns, start, associated, index, /*early=*/false);
  }
}

void Processor::AddAppeared(int64_t index) {
  appeared_defs_.clear();
  for (int id : people_->appeared()) {
    auto track = std::make_unique<SubjectTrack>(setup_, SubjectName(id), true);
    if (const auto lost = lost_revisions_.find(id); lost != lost_revisions_.end())
      track->ContinueRevisionsFrom(lost->second);
    track->first_index = index;
    appeared_defs_.push_back(SubjectDef(*track));
    subjects_[id] = std::move(track);
  }
}

void Processor::StartSolves(const FrameSet& set, int64_t clock_ns, int64_t start,
                            int64_t associated, int64_t index, bool early) {
  const std::vector<TrackedSubject>& tracked = people_->subjects();
  SolveBatch& batch = batches_[index & 1];
  batch.tracks.clear();
  for (const TrackedSubject& s : tracked) {
    auto it = subjects_.find(s.id);
    MOCAP_CHECK(it != subjects_.end());
    batch.tracks.push_back(it->second.get());
  }
  batch.set = &set;
  batch.index = index;
  // With overlap_sets and a thread to spare the solves may go on after this returns, beside the
  // next set's association (Settle finishes them). They then read a copy of the tracker's
  // subjects (the next Update rewrites its own) and this set (the next is assembled into the
  // other).
  const bool overlap = setup_.overlap_sets && workers_->threads() > 1;
  if (overlap) batch.subjects = tracked;
  const std::vector<TrackedSubject>* subjects = overlap ? &batch.subjects : &tracked;
  // A bone fit due at this frame is applied before the subject's solve, on its thread (after
  // its last solve: the fit changes the solver); Settle sends the new definition.
  auto solve = [this, &batch, subjects, clock_ns, start, associated, index,
                offset = received_minus_clock_ns_](int i) {
    SubjectTrack& track = *batch.tracks[i];
    SubjectTrack::Solved& solved = track.solved(index);
    solved.skeleton_changed = setup_.tracking.fit_bones && track.ApplyBoneFit(index);
    if (solved.skeleton_changed) solved.definition = SubjectDef(track);
    const TrackedSubject& s = (*subjects)[i];
    Solve(track, s.seen ? &s.keypoints : nullptr, *batch.set, clock_ns, start, associated, index,
          offset);
  };
  const int n = static_cast<int>(tracked.size());
  if (early) {
    // Each subject's solve waits for its last one (the batch still running).
    std::vector<int> after(n, -1);
    for (int i = 0; i < n; ++i) {
      const auto& last = solving_->tracks;
      const auto it = std::find(last.begin(), last.end(), batch.tracks[i]);
      if (it != last.end()) after[i] = static_cast<int>(it - last.begin());
    }
    workers_->StartNext(n, solve, std::move(after));
    return;
  }
  solving_ = &batch;
  solves_pending_ = true;
  if (overlap) {
    workers_->Start(n, solve);
  } else {
    workers_->Run(n, solve);  // one subject: on this thread, no hand-over
    Settle();
  }
}

int64_t Processor::LastReceivedNs(const FrameSet& set, int64_t fallback_ns,
                                  int64_t received_minus_clock_ns) const {
  int64_t last_arrival = std::numeric_limits<int64_t>::min();
  for (int c = 0; c < set.num_cameras(); ++c)
    if (set.present[c]) last_arrival = std::max(last_arrival, set.views[c].arrival_time_ns);
  // Views carry the pipeline clock (live: the monotonic receive time, offset 0; replay: the
  // recorded time, offset by how far this process is from it).
  return set.num_present > 0 ? last_arrival + received_minus_clock_ns : fallback_ns;
}

pb::SkeletonDef Processor::SubjectDef(SubjectTrack& track) const {
  // With its bone lengths fitted, the subject's own skeleton.
  pb::SkeletonDef def =
      track.bone_fit() == nullptr
          ? skeleton_def_
          : SkeletonDefFromSkeleton(track.ik()->ScaledSkeleton(), "", setup_.unit_m,
                                    {skeleton_def_.humanoid_bones().begin(),
                                     skeleton_def_.humanoid_bones().end()});
  def.set_subject(track.name());
  def.set_revision(track.skeleton_revision());
  return def;
}

void Processor::EndSubject(int id) {
  auto it = subjects_.find(id);
  if (it == subjects_.end()) return;
  SubjectTrack& track = *it->second;
  sink_track_ = &track;
  track.Flush(sink_);
  // It is in every frame up to the one begun last, which carries it no more.
  for (size_t i = 0; i + 1 < pending_.size(); ++i) HoldIn(track, &pending_[i]);
  if (pending_.size() >= 2) track.last_frame_number = pending_[pending_.size() - 2].out->frame.frame_number();
  pb::SubjectEvent& event = pending_.back().out->events.emplace_back();
  event.set_instance_id(setup_.instance_id);
  event.set_subject(track.name());
  event.set_kind(pb::SubjectEvent::LOST);
  event.set_frame_number(track.last_frame_number);
  lost_revisions_[id] = track.skeleton_revision();
  subjects_.erase(it);
}

void Processor::Solve(SubjectTrack& track, const KeypointFrame3D* points, const FrameSet& set,
                      int64_t clock_ns, int64_t start, int64_t triangulated, int64_t index,
                      int64_t received_minus_clock_ns) {
  const int64_t solve_start = MonotonicNs();
  double reprojection_sum = 0;
  int valid_points = 0;
  std::vector<Eigen::Vector3d>& keypoints_m = track.keypoints_m;
  std::vector<double>& weights = track.weights;
  const int K = track_keypoints_;
  keypoints_m.resize(K);
  weights.resize(K);
  for (int k = 0; k < K; ++k) {
    const Keypoint3D* p = points ? &points->keypoints[k] : nullptr;
    if (p && p->valid()) {
      keypoints_m[k] = p->position_m;
      weights[k] = p->confidence;
      reprojection_sum += p->reprojection_error_px;
      ++valid_points;
    } else {
      keypoints_m[k].setConstant(std::numeric_limits<double>::quiet_NaN());
      weights[k] = 0.0;
    }
  }
  // A subject the tracker did not find this frame fails its solve, as one person with no
  // keypoints does: the IK starts afresh when it is found again.
  SubjectTrack::Solved& out = track.solved(index);
  const IkStageResult ik = track.ik()->Solve(keypoints_m, weights, out.channels);
  const int64_t solved = MonotonicNs();
  if (points && !ik.ok) stats_->ik_failures.fetch_add(1);
  if (ik.outliers > 0) stats_->ik_outliers.fetch_add(static_cast<uint64_t>(ik.outliers));

  // Several people: a full solve may go into the subject's bone fit.
  if (!single_ && setup_.tracking.fit_bones && points && ik.ok && !ik.partial)
    track.CollectForBoneFit(index, bone_fit_plan_);

  SubjectFrameMeta& meta = out.meta;
  meta.index = index;
  meta.skeleton_revision = track.skeleton_revision();
  meta.frame_number = set.frame_number;
  meta.capture_time_ns = set.capture_time_ns;
  meta.last_received_ns = LastReceivedNs(set, solved, received_minus_clock_ns);
  meta.ready_ns = solved;
  meta.assembly_ns = clock_ns == kNoClock ? 0 : clock_ns - set.first_arrival_ns;
  meta.triangulate_ns = triangulated - start;
  meta.ik_ns = solved - solve_start;
  int views = 0;
  if (points) {
    for (int p : points->person_per_view) views += p >= 0;
    if (single_) views = set.num_present;
  }
  meta.views = static_cast<uint32_t>(views);
  meta.reprojection_error_px =
      valid_points ? static_cast<float>(reprojection_sum / valid_points) : 0.0f;
  meta.ik_cost = static_cast<float>(ik.cost);
  if (!ik.ok) {
    meta.tracking = pb::TRACKING_LOST;
  } else if (ik.initialised || !track.tracking) {
    meta.tracking = pb::TRACKING_INITIALIZING;
  } else if (ik.partial || !set.complete() || valid_points < bound_keypoints_) {
    meta.tracking = pb::TRACKING_DEGRADED;
  } else {
    meta.tracking = pb::TRACKING_OK;
  }
  track.tracking = ik.ok;
  // The keypoints' confidence, times the solver's: low where only its prior held the joint.
  const Span<const double> ik_confidence =
      ik.ok ? track.ik()->joint_confidence() : Span<const double>();
  for (size_t j = 0; j < joint_keypoints_.size(); ++j) {
    float sum = 0;
    if (points)
      for (int k : joint_keypoints_[j]) sum += points->keypoints[k].confidence;
    const int n = static_cast<int>(joint_keypoints_[j].size());
    const int parent = setup_.skeleton->parent(static_cast<int>(j));
    meta.joint_confidence[j] = !ik.ok        ? 0.0f
                               : n > 0       ? sum / n
                               : parent >= 0 ? meta.joint_confidence[parent]
                                             : 0.0f;
  }
  if (ik.ok) {
    for (size_t j = 0; j < joint_keypoints_.size(); ++j)
      meta.joint_confidence[j] *= static_cast<float>(ik_confidence[j]);
  }
  if (valid_points > 0) stats_->AddSolve(meta.reprojection_error_px, ik.cost);
  // Re-acquired after tracking was lost: the filter starts a new segment (no blending across).
  out.reset = ik.ok && ik.initialised && track.solves > 0;
  ++track.solves;
}

void Processor::PushSolved(SubjectTrack& track, int64_t index) {
  Pending& pending = pending_.back();
  const SubjectTrack::Solved& solved = track.solved(index);
  SubjectFrameMeta& meta = track.NextMeta();
  meta = solved.meta;
  if (!single_) {
    pending.ik_ns += meta.ik_ns;
    pending.ready_ns = std::max(pending.ready_ns, meta.ready_ns);
  }
  sink_track_ = &track;
  track.Push(solved.channels.data(), solved.reset, sink_);
}

void Processor::AddPose(SubjectTrack& track, const SubjectFrameMeta& meta,
                        const double* channels, bool valid, int64_t filter_ns) {
  MOCAP_CHECK(!pending_.empty() && meta.index >= pending_.front().index &&
              meta.index <= pending_.back().index);
  Pending& pending = pending_[static_cast<size_t>(meta.index - pending_.front().index)];
  pb::Frame& frame = pending.out->frame;
  pb::SubjectPose* pose = frame.add_subjects();
  pose->set_subject(track.name());
  track.encoder().Encode(channels, pose);
  pose->set_tracking(valid ? meta.tracking : pb::TRACKING_LOST);
  pose->set_views(meta.views);
  pose->set_reprojection_error_px(meta.reprojection_error_px);
  pose->set_ik_cost(meta.ik_cost);
  pose->set_skeleton_revision(meta.skeleton_revision);
  auto* confidence = pose->mutable_joint_confidence();
  const int n = setup_.skeleton->num_joints();
  confidence->Resize(n, 0.0f);
  for (int j = 0; j < n; ++j) confidence->Set(j, valid ? meta.joint_confidence[j] : 0.0f);
  track.last_frame_number = meta.frame_number;
  if (!single_) track.last_pose = *pose;
  pending.filter_ns += filter_ns;
  if (single_) {  // the frame's figures are the subject's
    pending.assembly_ns = meta.assembly_ns;
    pending.triangulate_ns = meta.triangulate_ns;
    pending.last_received_ns = meta.last_received_ns;
    pending.ik_ns = meta.ik_ns;
    pending.ready_ns = meta.ready_ns;
  }
}

void Processor::HoldIn(const SubjectTrack& track, Pending* pending) const {
  if (track.first_index < 0 || track.first_index > pending->index) return;
  pb::Frame& frame = pending->out->frame;
  for (const pb::SubjectPose& pose : frame.subjects())
    if (pose.subject() == track.name()) return;
  pb::SubjectPose* held = frame.add_subjects();
  *held = track.last_pose;
  held->set_subject(track.name());
  held->set_tracking(pb::TRACKING_LOST);
  held->set_views(0);
  for (int j = 0; j < held->joint_confidence_size(); ++j) held->set_joint_confidence(j, 0.0f);
}

void Processor::Release(bool all) {
  int64_t held = std::numeric_limits<int64_t>::max();
  if (!all) {
    if (single_) held = single_->OldestHeldIndex();
    for (const auto& [id, track] : subjects_) held = std::min(held, track->OldestHeldIndex());
  }
  while (!pending_.empty() && pending_.front().index < held) {
    Pending p = std::move(pending_.front());
    pending_.pop_front();
    pb::Frame& frame = p.out->frame;
    // One person: a frame its filter discarded (a reset) never goes out. Several: every frame
    // does, with whoever is in it (maybe nobody).
    if (single_ && frame.subjects_size() == 0) {
      spare_.push_back(std::move(p.out));
      continue;
    }
    // Several people: a subject is in every frame from its first until it is lost. Frames its
    // filter dropped (a long gap) hold its last pose, lost.
    for (const auto& [id, track] : subjects_) HoldIn(*track, &p);
    auto* subjects = frame.mutable_subjects();
    for (int i = 1; i < subjects->size(); ++i)
      for (int j = i; j > 0 && NaturalLess(subjects->Get(j).subject(), subjects->Get(j - 1).subject()); --j)
        subjects->SwapElements(j, j - 1);
    frame.set_sequence(++sequence_);
    const int64_t now = MonotonicNs();
    pb::StageLatency* latency = frame.mutable_latency();
    latency->set_assembly_ns(p.assembly_ns);
    latency->set_triangulate_ns(p.triangulate_ns);
    latency->set_ik_ns(p.ik_ns);
    latency->set_filter_ns(p.filter_ns);
    latency->set_lookahead_ns(std::max<int64_t>(0, now - p.ready_ns - p.filter_ns));
    latency->set_queue_ns(0);
    latency->set_pipeline_ns(0);
    p.out->last_arrival_ns = p.last_received_ns;
    emit_(std::move(p.out));
  }
}

}  // namespace mocap
