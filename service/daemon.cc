#include "service/daemon.h"

#include <spdlog/spdlog.h>

#include <random>
#include <zmq.hpp>

#include "ik/bvh.h"
#include "ik/input_error.h"
#include "service/clock.h"
#include "service/processor.h"
#include "service/skeleton_wire.h"

namespace mocap {
namespace {

uint64_t NewInstanceId() {
  std::random_device device;
  uint64_t id = 0;
  while (id == 0) id = (static_cast<uint64_t>(device()) << 32) ^ device();
  return id;
}

double UnitMetres(const std::string& units) {
  if (units == "m") return 1.0;
  if (units == "mm") return 0.001;
  return 0.01;
}

}  // namespace

Daemon::Daemon(Config config)
    : config_(std::move(config)),
      instance_id_(NewInstanceId()),
      context_(std::make_unique<zmq::context_t>(1)) {
  CheckConfig(config_);
  if (config_.input.source == SourceKind::kBvh) {
    Bvh clip = ReadBvh(config_.input.bvh.clip);
    skeleton_ = clip.skeleton;
    unit_m_ = UnitMetres(config_.skeleton.units);
    source_ =
        std::make_unique<BvhSource>(config_.input.bvh, skeleton_, std::move(clip.motion.values),
                                    clip.motion.frame_time_s, clip.motion.num_frames);
  } else {
    throw InputError(config_.source, std::string("field 'input.source': '") +
                                         SourceKindName(config_.input.source) +
                                         "' is not available in this build yet");
  }
  const double fps = config_.input.fps > 0 ? config_.input.fps : source_->fps();
  for (const std::string& camera : source_->cameras()) stats_.RegisterCamera(camera);

  const std::vector<std::string> bones = HumanoidBones(skeleton_, config_.skeleton.humanoid_bones);
  skeleton_def_ = SkeletonDefFromSkeleton(skeleton_, config_.skeleton.subject, unit_m_, bones);

  input_queue_ = std::make_unique<InputQueue>(
      config_.pipeline.input_queue,
      source_->lossless() ? FullPolicy::kBlock : FullPolicy::kDropOldest);
  output_queue_ =
      std::make_unique<OutputQueue>(config_.pipeline.output_queue, FullPolicy::kDropOldest);

  ProcessorSetup setup;
  setup.skeleton = &skeleton_;
  setup.unit_m = unit_m_;
  setup.subject = config_.skeleton.subject;
  setup.wire_from_world = WireFromWorld(config_.skeleton.world_up);
  setup.fps = fps;
  setup.filter = config_.filter;
  setup.instance_id = instance_id_;
  processor_ = std::make_unique<Processor>(
      setup, &stats_, [this] { return output_pool_.Acquire(); },
      [this](std::unique_ptr<OutputFrame> frame) {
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
  info_.set_frame_rate_hz(fps);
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
    try {
      source_->Run(ctx);
    } catch (const std::exception& e) {
      spdlog::error("source {}: {}", source_->name(), e.what());
    }
    source_done_ = true;
    input_queue_->Close();
  });
  spdlog::info(
      "mocapd {} instance {:016x}: source {}, filter {} (lookahead {}), publishing on {} "
      "(control {})",
      MOCAP_VERSION, instance_id_, source_->name(), processor_->filter_name(),
      processor_->lookahead(), data_endpoint(), control_endpoint());
}

void Daemon::RunProcessing() {
  int64_t clock_ns = 0;
  for (;;) {
    std::optional<std::unique_ptr<InputEvent>> event =
        input_queue_->Pop(std::chrono::milliseconds(5));
    if (event) {
      std::unique_ptr<InputEvent> e = std::move(*event);
      clock_ns = std::max(clock_ns, e->arrival_ns);
      try {
        processor_->Process(*e, clock_ns);
      } catch (const std::exception& ex) {
        // A programmer error in a stage must not take the daemon down with it mid-session.
        spdlog::error("processing frame {}: {}", e->frame_number, ex.what());
      }
      input_pool_.Release(std::move(e));
    } else if (input_queue_->closed()) {
      break;
    } else if (!source_->lossless()) {
      clock_ns = std::max(clock_ns, MonotonicNs());
      processor_->Tick(clock_ns);
    }
  }
  processor_->Flush(clock_ns);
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
  publisher_->Stop();
  spdlog::info("mocapd instance {:016x} stopped: {}", instance_id_, stats_.StatsLine());
}

pb::Status Daemon::GetStatus() {
  pb::Status status;
  *status.mutable_info() = info_;
  *status.mutable_stats() = stats_.Stats();
  const int64_t now = MonotonicNs();
  uint32_t active = 0;
  for (pb::CameraStatus& camera : stats_.Cameras(now, kNsPerS)) {
    active += camera.active();
    *status.add_cameras() = std::move(camera);
  }
  status.set_active_cameras(active);
  status.set_uptime_ns(started_ ? now - start_mono_ns_ : 0);
  status.set_last_sequence(publisher_->last_sequence());
  status.mutable_recording()->set_active(false);
  return status;
}

bool Daemon::StartRecording(const std::string&, pb::RecordingStatus* status, std::string* error) {
  *error = "recording is not available in this build yet";
  status->set_active(false);
  return false;
}

bool Daemon::StopRecording(pb::RecordingStatus* status, std::string* error) {
  *error = "not recording";
  status->set_active(false);
  return false;
}

}  // namespace mocap
