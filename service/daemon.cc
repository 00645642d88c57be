#include "service/daemon.h"

#include <spdlog/spdlog.h>

#include <random>
#include <zmq.hpp>

#include "ik/bvh.h"
#include "ik/input_error.h"
#include "service/clock.h"
#include "service/config_reader.h"
#include "service/sources/openpose_source.h"
#include "service/pipeline/processor.h"
#include "service/output/recorder.h"
#include "service/sources/replay_source.h"
#include "service/output/skeleton_wire.h"
#include "service/sources/synthetic_source.h"
#include "service/sources/zmq_source.h"
#include "session.pb.h"

namespace mocap {
namespace {

uint64_t NewInstanceId() {
  std::random_device device;
  uint64_t id = 0;
  while (id == 0) id = (static_cast<uint64_t>(device()) << 32) ^ device();
  return id;
}

// The skeleton file's hierarchy, its 'Frame Time' line and its first frame (the rest pose the
// IK starts from), text exactly as written: the session header keeps it, so a replay builds
// the very same skeleton and rest pose. Text without them comes back as it is (for ParseBvh to
// name what is missing).
std::string HierarchyAndFirstFrame(const std::string& text) {
  const size_t motion = text.find("\nMOTION");
  if (motion == std::string::npos) return text;
  const size_t frame_time = text.find("Frame Time", motion);
  if (frame_time == std::string::npos) return text;
  const size_t frame_time_end = text.find('\n', frame_time);
  std::string first;
  size_t line = frame_time_end;
  while (line != std::string::npos && line + 1 < text.size()) {
    const size_t end = text.find('\n', line + 1);
    first = text.substr(line + 1, end == std::string::npos ? std::string::npos : end - line - 1);
    if (first.find_first_not_of(" \t\r") != std::string::npos) break;
    first.clear();
    line = end;
  }
  return text.substr(0, motion + 1) + "MOTION\nFrames: " + (first.empty() ? "0" : "1") + "\n" +
         text.substr(frame_time, frame_time_end == std::string::npos ? std::string::npos
                                                                      : frame_time_end - frame_time) +
         "\n" + (first.empty() ? "" : first + "\n");
}

double UnitMetres(const std::string& units, double otherwise) {
  if (units == "m") return 1.0;
  if (units == "cm") return 0.01;
  if (units == "mm") return 0.001;
  return otherwise;
}

// Errors of files named by a field get the field in front.
template <typename F>
auto WithField(const std::string& field, F&& f) -> decltype(f()) {
  try {
    return f();
  } catch (const InputError& e) {
    throw WithFieldName(e, field);
  }
}

}  // namespace

Daemon::Daemon(Config config)
    : config_(std::move(config)),
      instance_id_(NewInstanceId()),
      context_(std::make_unique<zmq::context_t>(1)) {
  CheckConfig(config_);
  if (config_.input.source == SourceKind::kBvh) {
    Bvh clip = WithField("input.bvh.clip", [&] { return ReadBvhClip(config_.input.bvh.clip); });
    skeleton_ = clip.skeleton;
    unit_m_ = UnitMetres(config_.skeleton.units, 0.01);
    source_ =
        std::make_unique<BvhSource>(config_.input.bvh, skeleton_, std::move(clip.motion.values),
                                    clip.motion.frame_time_s, clip.motion.num_frames);
    fps_ = source_->fps();
  } else {
    BuildCameraInput();
  }
  if (config_.input.fps > 0) fps_ = config_.input.fps;
  for (const std::string& camera : source_->cameras()) stats_.RegisterCamera(camera);

  const std::vector<std::string> bones = WithField("skeleton.humanoid_bones", [&] {
    return HumanoidBones(skeleton_, config_.skeleton.humanoid_bones);
  });
  skeleton_def_ = SkeletonDefFromSkeleton(skeleton_, config_.skeleton.subject, unit_m_, bones);

  input_queue_ = std::make_unique<InputQueue>(
      config_.pipeline.input_queue,
      source_->lossless() ? FullPolicy::kBlock : FullPolicy::kDropOldest);
  output_queue_ =
      std::make_unique<OutputQueue>(config_.pipeline.output_queue, FullPolicy::kDropOldest);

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
  }
  setup_ = std::make_unique<ProcessorSetup>(setup);
  processor_ = std::make_unique<Processor>(
      setup, &stats_, [this] { return output_pool_.Acquire(); },
      [this](std::unique_ptr<OutputFrame> frame) {
        if (recorder_) recorder_->RecordOutput(frame->frame);
        if (verifier_) verifier_->Check(frame->frame);
        frame->enqueue_ns = MonotonicNs();
        if (auto dropped = output_queue_->Push(std::move(frame))) {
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
  info_.add_subjects(config_.skeleton.subject);
  info_.set_source(source_->name());
  info_.set_lookahead_frames(processor_->lookahead());
  info_.set_filter(processor_->filter_name());

  publisher_ = std::make_unique<Publisher>(*context_, config_.publish, config_.logging, &stats_,
                                           this, output_queue_.get(), &output_pool_);
}

void Daemon::BuildCameraInput() {
  const InputConfig& in = config_.input;
  const std::string* map_path = &config_.skeleton.keypoint_map;
  std::string skeleton_bvh_text;
  if (in.source == SourceKind::kReplay) {
    // Rotated parts go in the order they were written, whatever order the shell listed them in.
    std::vector<std::pair<int64_t, std::string>> parts;
    for (const std::string& file : config_.input.replay.files)
      parts.emplace_back(
          WithField("input.replay.files",
                    [&] { return SessionReader(file).header().creation_time_unix_ns; }),
          file);
    std::stable_sort(parts.begin(), parts.end(),
                     [](const auto& a, const auto& b) { return a.first < b.first; });
    for (size_t i = 0; i < parts.size(); ++i) config_.input.replay.files[i] = parts[i].second;
    // The session says what the recording daemon ran: rig, layout, skeleton, keypoint map and
    // its processing settings.
    const SessionSetup session =
        WithField("input.replay.files", [&] { return ReadSessionSetup(in.replay.files[0]); });
    if (!session.config_yaml.empty())
      ApplyProcessingConfig(session.config_yaml, in.replay.files[0] + " (config record)", &config_);
    rig_ = session.header.rig;
    config_.input.layout = session.header.keypoint_layout;
    skeleton_bvh_text = session.header.skeleton_bvh;
    keypoint_map_yaml_ = session.header.keypoint_map_yaml;
    if (!(session.header.frame_rate_hz > 0))
      throw WithFieldName(InputError(in.replay.files[0], "the session header has no frame rate"),
                          "input.replay.files");
    fps_ = session.header.frame_rate_hz;
  }
  // The skeleton and its rest pose come from one text: the session's, or the file's hierarchy
  // and first frame (which the recording then keeps).
  const bool recorded = !skeleton_bvh_text.empty();
  if (!recorded) {
    skeleton_bvh_text = HierarchyAndFirstFrame(
        WithField("skeleton.bvh", [&] { return ReadFileText(config_.skeleton.bvh); }));
  }
  // Position channels that only repeat the offsets (WithoutOffsetPositions) are the same
  // skeleton: it binds to the models and rest poses of the usual layout.
  Bvh bvh = WithoutOffsetPositions(
      recorded ? ParseBvh(skeleton_bvh_text, in.replay.files[0] + " (skeleton)")
               : WithField("skeleton.bvh",
                           [&] { return ParseBvh(skeleton_bvh_text, config_.skeleton.bvh); }));
  skeleton_ = std::move(bvh.skeleton);
  if (bvh.motion.num_frames > 0) rest_channels_.assign(bvh.motion.frame(0), bvh.motion.frame(1));
  skeleton_bvh_text_ = skeleton_bvh_text;
  if (!keypoint_map_yaml_.empty()) {
    keypoint_map_ = ParseKeypointMap(
        keypoint_map_yaml_,
        in.source == SourceKind::kReplay ? in.replay.files[0] + " (keypoint map)" : *map_path,
        skeleton_);
  } else {
    keypoint_map_yaml_ =
        WithField("skeleton.keypoint_map", [&] { return ReadFileText(*map_path); });
    keypoint_map_ = WithField("skeleton.keypoint_map", [&] {
      return ParseKeypointMap(keypoint_map_yaml_, *map_path, skeleton_);
    });
  }
  unit_m_ = UnitMetres(config_.skeleton.units, keypoint_map_.skeleton_unit_m);

  const KeypointLayout* layout = FindKeypointLayout(config_.input.layout);
  MOCAP_CHECK(layout != nullptr);
  switch (in.source) {
    case SourceKind::kSynthetic: {
      auto rig = WithField("input.synthetic",
                           [&] { return MakeSyntheticRig(in.synthetic, *map_path, RealtimeNs()); });
      rig_ = rig->rig();
      layout = &rig->layout();
      source_ = std::make_unique<SyntheticSource>(in.synthetic, std::move(rig));
      fps_ = source_->fps();
      break;
    }
    case SourceKind::kZmq: {
      rig_ = WithField("input.calibration", [&] { return ReadCalibration(in.calibration); });
      for (size_t i = 0; i < in.zmq.cameras.size(); ++i)
        if (rig_.Find(in.zmq.cameras[i].name) < 0)
          throw InputError(
              config_.source, "field 'input.zmq.cameras[" + std::to_string(i) +
                                  "].name': camera '" + in.zmq.cameras[i].name + "' is not in " +
                                  in.calibration + " (cameras there: " +
                                  [&] {
                                    std::string names;
                                    for (const std::string& n : rig_.Names())
                                      names += (names.empty() ? "" : ", ") + n;
                                    return names;
                                  }() +
                                  ")");
      fps_ = in.fps;  // CheckConfig: required
      source_ = std::make_unique<ZmqSource>(in.zmq, rig_, *layout, fps_);
      break;
    }
    case SourceKind::kOpenPose:
      rig_ = WithField("input.calibration", [&] { return ReadCalibration(in.calibration); });
      fps_ = in.openpose.fps;
      source_ = std::make_unique<OpenPoseSource>(in.openpose, rig_, *layout);
      break;
    case SourceKind::kReplay:
      source_ = std::make_unique<ReplaySource>(in.replay, rig_, *layout, fps_);
      break;
    case SourceKind::kBvh:
      break;
  }
  // The stages use the rig exactly as a replay will read it back from a session header (the
  // file stores Rodrigues vectors, so rotations round-trip only to the last bit): live and
  // replayed runs then compute with the same numbers.
  recorded_rig_ = rig_;
  if (in.source != SourceKind::kReplay) {
    SessionHeader h;
    h.rig = rig_;
    pb::SessionHeader message;
    ToProto(h, &message);
    rig_ = FromProto(message, "rig").rig;
  }
  if (keypoint_map_.layout != layout)
    throw InputError(config_.source, "field 'skeleton.keypoint_map': the map is for " +
                                         keypoint_map_.layout->name +
                                         " keypoints but the input delivers " + layout->name);
  if (rig_.size() > 32) throw InputError(config_.source, "the rig has more than 32 cameras");
}

Daemon::~Daemon() { Stop(); }

const std::string& Daemon::data_endpoint() const { return publisher_->data_endpoint(); }
const std::string& Daemon::control_endpoint() const { return publisher_->control_endpoint(); }

void Daemon::Bind() {
  MOCAP_CHECK(!bound_);
  publisher_->Bind();
  bound_ = true;
}

void Daemon::Start() {
  MOCAP_CHECK(!started_);
  if (!bound_) Bind();
  start_mono_ns_ = MonotonicNs();
  start_real_ns_ = RealtimeNs();
  info_.set_start_time_ns(start_real_ns_);
  publisher_->SetInfo(info_);
  publisher_->SetSkeleton(skeleton_def_);
  if (config_.recording.enabled) {
    std::string error;
    if (!recorder_)
      throw InputError(config_.source,
                       "field 'recording.enabled': the bvh source has nothing to record");
    if (!recorder_->Start("", &error))
      throw InputError(config_.source, "field 'recording.dir': " + error);
  }
  started_ = true;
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
    std::optional<std::unique_ptr<InputEvent>> event = input_queue_->Pop(wait, &empty_at);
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
