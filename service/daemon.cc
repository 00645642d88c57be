#include "service/daemon.h"

#include <spdlog/spdlog.h>

#include <random>
#include <zmq.hpp>

#include "ik/input_error.h"
#include "service/clock.h"
#include "service/config_reader.h"
#include "service/input_setup.h"
#include "service/output/recorder.h"
#include "service/output/skeleton_wire.h"
#include "service/output/viewer/viewer_server.h"
#include "service/pipeline/processor.h"
#include "service/sources/replay_source.h"
#include "session.pb.h"

namespace mocap {
namespace {

uint64_t NewInstanceId() {
  std::random_device device;
  uint64_t id = 0;
  while (id == 0) id = (static_cast<uint64_t>(device()) << 32) ^ device();
  return id;
}

}  // namespace

Daemon::Daemon(Config config)
    : config_(std::move(config)),
      instance_id_(NewInstanceId()),
      context_(std::make_unique<zmq::context_t>(1)) {
  CheckConfig(config_);
  InputSetup input = BuildInput(&config_);
  skeleton_ = std::move(input.skeleton);
  rest_channels_ = std::move(input.rest_channels);
  unit_m_ = input.unit_m;
  rig_ = std::move(input.rig);
  recorded_rig_ = std::move(input.recorded_rig);
  keypoint_map_ = std::move(input.keypoint_map);
  keypoint_map_yaml_ = std::move(input.keypoint_map_yaml);
  skeleton_bvh_text_ = std::move(input.skeleton_bvh_text);
  fps_ = input.fps;
  source_ = std::move(input.source);
  for (const std::string& camera : source_->cameras()) stats_.RegisterCamera(camera);

  const std::vector<std::string> bones = WithField("skeleton.humanoid_bones", [&] {
    return HumanoidBones(skeleton_, config_.skeleton.humanoid_bones);
  });
  skeleton_def_ = SkeletonDefFromSkeleton(skeleton_, config_.skeleton.subject, unit_m_, bones);

  // A lossless source (a file played as fast as possible) loses nothing on either side of the
  // pipeline: the stages wait for room instead. A live source drops the oldest, so a slow stage
  // costs old frames, never latency.
  const FullPolicy full = source_->lossless() ? FullPolicy::kBlock : FullPolicy::kDropOldest;
  input_queue_ = std::make_unique<InputQueue>(config_.pipeline.input_queue, full);
  output_queue_ = std::make_unique<OutputQueue>(config_.pipeline.output_queue, full);

  if (config_.input.source != SourceKind::kBvh) {
    SessionHeader header;
    header.software_version = std::string("mocapd ") + MOCAP_VERSION;
    header.rig = recorded_rig_;
    header.keypoint_layout = keypoint_map_.layout->name;
    header.skeleton_bvh = skeleton_bvh_text_;
    header.keypoint_map_yaml = keypoint_map_yaml_;
    header.frame_rate_hz = fps_;
    char source[96];
    std::snprintf(source, sizeof(source), "mocapd %s, source %s, instance %016llx", MOCAP_VERSION,
                  source_->name().c_str(), static_cast<unsigned long long>(instance_id_));
    header.source = source;
    recorder_ = std::make_unique<Recorder>(config_.recording, std::move(header),
                                           ProcessingConfigYaml(config_),
                                           static_cast<size_t>(config_.pipeline.recorder_queue));
  }
  if (config_.input.source == SourceKind::kReplay)
    verifier_ = std::make_unique<ReplayVerifier>(config_.input.replay.files);

  ProcessorSetup setup;
  setup.skeleton = &skeleton_;
  setup.rest_channels = rest_channels_;
  setup.unit_m = unit_m_;
  setup.subject = config_.skeleton.subject;
  setup.wire_from_world = WireFromWorld(config_.skeleton.world_up);
  setup.fps = fps_;
  setup.filter = config_.filter;
  setup.instance_id = instance_id_;
  if (config_.input.source != SourceKind::kBvh) {
    setup.rig = &rig_;
    setup.keypoint_map = &keypoint_map_;
    setup.assembly = config_.input.assembly;
    setup.assembly_timeout_frames = config_.input.assembly_timeout_frames;
    setup.assembly_adaptive_timeout = config_.input.assembly_adaptive_timeout;
    setup.assembly_min_timeout_ms = config_.input.assembly_min_timeout_ms;
    setup.assembly_max_pending = config_.input.assembly_max_pending;
    setup.triangulation = config_.triangulation;
    setup.ik = config_.ik;
    setup.tracking = config_.tracking;
    setup.subject_threads = config_.pipeline.subject_threads;
    // Input on a recorded or simulated clock (replays, rigs and files not paced in real time)
    // may keep the processing thread busy with the next set while the last one's solves finish.
    setup.overlap_sets = !source_->wall_clock();
    setup.humanoid_bones = bones;
  }
  setup_ = std::make_unique<ProcessorSetup>(setup);
  processor_ = std::make_unique<Processor>(
      setup, &stats_, [this] { return output_pool_.Acquire(); },
      [this](std::unique_ptr<OutputFrame> frame) {
        if (recorder_) recorder_->RecordOutput(frame->frame);
        if (verifier_) verifier_->Check(frame->frame);
        frame->enqueue_ns = MonotonicNs();
        // A dropped frame's subject changes go out with the frame after it (so a subject's
        // definition still comes before its first frame published, its loss after its last).
        auto keep_changes = [](std::unique_ptr<OutputFrame>& dropped,
                               std::unique_ptr<OutputFrame>& next) {
          if (dropped->skeletons.empty() && dropped->events.empty()) return;
          next->skeletons.insert(next->skeletons.begin(),
                                 std::make_move_iterator(dropped->skeletons.begin()),
                                 std::make_move_iterator(dropped->skeletons.end()));
          next->events.insert(next->events.begin(),
                              std::make_move_iterator(dropped->events.begin()),
                              std::make_move_iterator(dropped->events.end()));
          dropped->skeletons.clear();
          dropped->events.clear();
        };
        if (auto dropped = output_queue_->Push(
                std::move(frame), [](std::unique_ptr<OutputFrame>&) {}, keep_changes)) {
          if (*dropped) {
            stats_.output_queue_drops.fetch_add(1);
            output_pool_.Release(std::move(*dropped));
          }
        }
      });

  info_.set_protocol_version(pb::PROTOCOL_VERSION_CURRENT);
  info_.set_instance_id(instance_id_);
  info_.set_frame_rate_hz(source_->output_rate_hz());
  pb::CoordinateSystem* cs = info_.mutable_coordinate_system();
  cs->set_handedness(pb::CoordinateSystem::RIGHT_HANDED);
  cs->set_up(pb::CoordinateSystem::AXIS_Y);
  cs->set_unit_m(1.0);
  info_.set_software_version(MOCAP_VERSION);
  // Several people: subjects come and go with the frames (OutputFrame.skeletons / events).
  if (!several_people()) info_.add_subjects(config_.skeleton.subject);
  info_.set_source(source_->name());
  info_.set_lookahead_frames(processor_->lookahead());
  info_.set_filter(processor_->filter_name());

  publisher_ = std::make_unique<Publisher>(*context_, config_.publish, config_.logging, &stats_,
                                           this, output_queue_.get(), &output_pool_);
  if (!config_.viewer.listen.empty()) {
    viewer_ = std::make_unique<ViewerServer>(config_.viewer, [this] { return GetStatus(); });
    viewer_->SetCameras(rig_, setup.wire_from_world);
  }
}

Daemon::~Daemon() { Stop(); }

const std::string& Daemon::data_endpoint() const { return publisher_->data_endpoint(); }
const std::string& Daemon::control_endpoint() const { return publisher_->control_endpoint(); }

void Daemon::Bind() {
  MOCAP_CHECK(!bound_);
  publisher_->Bind();
  if (viewer_) viewer_->Bind();
  bound_ = true;
}

void Daemon::Start() {
  MOCAP_CHECK(!started_);
  if (!bound_) Bind();
  start_mono_ns_ = MonotonicNs();
  start_real_ns_ = RealtimeNs();
  info_.set_start_time_ns(start_real_ns_);
  publisher_->SetInfo(info_);
  if (!several_people()) publisher_->SetSkeleton(skeleton_def_);
  if (config_.recording.enabled) {
    std::string error;
    if (!recorder_)
      throw InputError(config_.source,
                       "field 'recording.enabled': the bvh source has nothing to record");
    if (!recorder_->Start("", &error))
      throw InputError(config_.source, "field 'recording.dir': " + error);
  }
  started_ = true;
  if (viewer_) {
    viewer_->SetInfo(info_);
    if (!several_people()) viewer_->SetSkeleton(skeleton_def_);
    viewer_->Start();
    publisher_->SetFrameTap(viewer_.get());
    spdlog::info("viewer: {}", viewer_->url());
  }
  publisher_->Start();
  processing_thread_ = std::thread([this] { RunProcessing(); });
  source_thread_ = std::thread([this] {
    SourceContext ctx;
    ctx.stop = &stop_source_;
    ctx.queue = input_queue_.get();
    ctx.pool = &input_pool_;
    ctx.stats = &stats_;
    ctx.zmq = context_.get();
    ctx.recorder = recorder_.get();
    try {
      source_->Run(ctx);
    } catch (const std::exception& e) {
      spdlog::error("source {}: {}", source_->name(), e.what());
      std::lock_guard<std::mutex> lock(source_error_mutex_);
      source_error_ = "source " + source_->name() + ": " + e.what();
    }
    source_done_ = true;
    input_queue_->Close();
  });
  spdlog::info(
      "mocapd {} instance {:016x}: source {} ({} cameras, {:.1f} fps), filter {} (lookahead {}), "
      "publishing on {} (control {})",
      MOCAP_VERSION, instance_id_, source_->name(), rig_.size(), source_->output_rate_hz(),
      processor_->filter_name(), processor_->lookahead(), data_endpoint(), control_endpoint());
}

void Daemon::RunProcessing() {
  int64_t clock_ns = std::numeric_limits<int64_t>::min();
  for (;;) {
    std::optional<std::unique_ptr<InputEvent>> event;
    // Several people: the last set's solves may still run. The next input already here goes
    // on beside them (its association); with none, this thread finishes them now, so that a
    // frame never waits for the next one.
    if (!processor_->settled()) {
      event = input_queue_->TryPop();
      if (!event) {
        try {
          processor_->Settle();
        } catch (const std::exception& ex) {
          spdlog::error("processing: {}", ex.what());
        }
      }
    }
    // Live sources stamp events as they enter the queue, so once the queue is seen empty at t,
    // every later event arrives after t: the clock may advance to t and pending camera sets
    // whose timeout passed go out on time, exactly as a replay of the recording will see it.
    std::chrono::nanoseconds wait = std::chrono::milliseconds(20);
    const std::optional<int64_t> next =
        source_->wall_clock() ? processor_->NextDeadline() : std::nullopt;
    const bool have_deadline = next.has_value();
    const int64_t deadline = next.value_or(0);
    if (have_deadline)
      wait =
          std::chrono::nanoseconds(std::clamp<int64_t>(deadline - MonotonicNs(), 0, 20 * kNsPerMs));
    int64_t empty_at = 0;
    if (!event) event = input_queue_->Pop(wait, &empty_at);
    if (event) {
      std::unique_ptr<InputEvent> e = std::move(*event);
      clock_ns = std::max(clock_ns, e->arrival_ns);
      e->arrival_ns = clock_ns;
      if (e->kind == InputEvent::Kind::kCamera) {
        e->camera.arrival_time_ns = clock_ns;
        if (recorder_) recorder_->RecordInput(e->camera);
      }
      try {
        processor_->Process(*e, clock_ns);
      } catch (const std::exception& ex) {
        // A broken invariant in a stage must not take the daemon down mid-session.
        spdlog::error("processing frame {}: {}", e->camera.frame_number, ex.what());
      }
      input_pool_.Release(std::move(e));
    } else if (input_queue_->closed()) {
      break;
    } else if (have_deadline && empty_at >= deadline) {
      clock_ns = std::max(clock_ns, empty_at);
      processor_->Tick(clock_ns);
    }
  }
  try {
    processor_->Flush();
  } catch (const std::exception& ex) {
    spdlog::error("flushing the pipeline: {}", ex.what());
  }
  if (verifier_) verifier_->Finish();
  // Finished once the publisher has sent what we made.
  while (output_queue_->size() > 0 && !stopped_)
    std::this_thread::sleep_for(std::chrono::milliseconds(1));
  {
    std::lock_guard<std::mutex> lock(finished_mutex_);
    finished_ = true;
  }
  finished_cv_.notify_all();
}

bool Daemon::WaitFinished(int64_t timeout_ms) {
  std::unique_lock<std::mutex> lock(finished_mutex_);
  return finished_cv_.wait_for(lock, std::chrono::milliseconds(timeout_ms),
                               [&] { return finished_.load(); });
}

void Daemon::Stop() {
  if (!started_ || stopped_) return;
  stop_source_ = true;
  if (source_thread_.joinable()) source_thread_.join();
  input_queue_->Close();
  if (processing_thread_.joinable()) processing_thread_.join();
  stopped_ = true;
  if (recorder_) recorder_->Stop();
  publisher_->Stop();
  if (viewer_) viewer_->Stop();
  spdlog::info("mocapd instance {:016x} stopped: {}", instance_id_,
               stats_.StatsLine(MonotonicNs()));
}

pb::Status Daemon::GetStatus() {
  pb::Status status;
  *status.mutable_info() = info_;
  const int64_t now = MonotonicNs();
  *status.mutable_stats() = stats_.Stats(now);
  uint32_t active = 0;
  for (pb::CameraStatus& camera : stats_.Cameras(now, kNsPerS)) {
    active += camera.active();
    *status.add_cameras() = std::move(camera);
  }
  status.set_active_cameras(active);
  status.set_uptime_ns(started_ ? now - start_mono_ns_ : 0);
  status.set_last_sequence(publisher_->last_sequence());
  if (recorder_) *status.mutable_recording() = recorder_->Status();
  status.set_source_error(source_error());
  if (viewer_) {
    const ViewerCounters c = viewer_->counters();
    pb::ViewerStatus* v = status.mutable_viewer();
    v->set_enabled(true);
    v->set_url(viewer_->url());
    v->set_clients(static_cast<uint32_t>(c.clients));
    v->set_frames_sent(c.frames_sent);
    v->set_frames_dropped(c.frames_dropped);
    v->set_refused_connections(c.refused_connections);
    v->set_malformed_messages(c.malformed_messages);
    v->set_http_requests(c.http_requests);
    v->set_bad_requests(c.bad_requests);
  }
  return status;
}

std::string Daemon::source_error() const {
  std::lock_guard<std::mutex> lock(source_error_mutex_);
  return source_error_;
}

bool Daemon::StartRecording(const std::string& path, pb::RecordingStatus* status,
                            std::string* error) {
  if (!recorder_) {
    *error = "the bvh source has no camera input to record";
    return false;
  }
  const bool ok = recorder_->Start(path, error);
  *status = recorder_->Status();
  return ok;
}

bool Daemon::StopRecording(pb::RecordingStatus* status, std::string* error) {
  if (!recorder_ || !recorder_->active()) {
    *error = "not recording";
    if (recorder_) *status = recorder_->Status();
    return false;
  }
  recorder_->Stop();
  *status = recorder_->Status();
  return true;
}

}  // namespace mocap
