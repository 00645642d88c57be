#include "service/output/publisher.h"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <zmq.hpp>

#include "ik/input_error.h"
#include "service/clients/cpp/curve_keys.h"
#include "service/clients/cpp/wire.h"
#include "service/clock.h"
#include "service/config_reader.h"

namespace mocap {
namespace {

constexpr int kMaxControlRequestBytes = 64 * 1024;
// A camera counts as active when it sent a frame within this window.
constexpr int64_t kActiveCameraWindowNs = kNsPerS;

void ConfigureServerSocket(zmq::socket_t& socket, const PublishConfig& config,
                           const CurveKeyPair* curve) {
  socket.set(zmq::sockopt::linger, 0);
  if (config.zmtp_heartbeat_ms > 0) {
    socket.set(zmq::sockopt::heartbeat_ivl, config.zmtp_heartbeat_ms);
    socket.set(zmq::sockopt::heartbeat_timeout, 3 * config.zmtp_heartbeat_ms);
    socket.set(zmq::sockopt::heartbeat_ttl, 3 * config.zmtp_heartbeat_ms);
  }
  if (curve != nullptr) {
    socket.set(zmq::sockopt::curve_server, 1);
    socket.set(zmq::sockopt::curve_secretkey, curve->secret_key);
  }
}

std::string BindOrThrow(zmq::socket_t& socket, const std::string& endpoint,
                        const std::string& field, const std::string& source) {
  try {
    socket.bind(endpoint);
  } catch (const zmq::error_t& e) {
    throw InputError(source, "field '" + field + "': cannot bind " + endpoint + ": " + e.what());
  }
  return socket.get(zmq::sockopt::last_endpoint);
}

// Replaces the definition of def's subject, or appends it.
void AddOrReplace(const pb::SkeletonDef& def, std::vector<pb::SkeletonDef>* set) {
  for (pb::SkeletonDef& s : *set) {
    if (s.subject() == def.subject()) {
      s = def;
      return;
    }
  }
  set->push_back(def);
}

}  // namespace

Publisher::Publisher(zmq::context_t& context, const PublishConfig& config,
                     const LoggingConfig& logging, PipelineStatsCollector* stats,
                     ControlHandler* handler, OutputQueue* queue, OutputPool* pool)
    : context_(context),
      config_(config),
      logging_(logging),
      stats_(stats),
      handler_(handler),
      queue_(queue),
      pool_(pool) {
  if (!config_.curve_secret_key_file.empty()) {
    if (!CurveAvailable())
      throw InputError(config_.curve_secret_key_file,
                       "field 'publish.curve.secret_key_file': this libzmq has no CURVE support");
    try {
      curve_ = std::make_unique<CurveKeyPair>(ReadCurveSecretKey(config_.curve_secret_key_file));
    } catch (const InputError& e) {
      throw WithFieldName(e, "publish.curve.secret_key_file");
    }
  }
}

Publisher::~Publisher() { Stop(); }

void Publisher::Bind() {
  const CurveKeyPair* curve = curve_.get();
  pub_ = std::make_unique<zmq::socket_t>(context_, zmq::socket_type::pub);
  ConfigureServerSocket(*pub_, config_, curve);
  pub_->set(zmq::sockopt::sndhwm, config_.send_hwm);
  if (config_.send_buffer_bytes > 0) pub_->set(zmq::sockopt::sndbuf, config_.send_buffer_bytes);
  router_ = std::make_unique<zmq::socket_t>(context_, zmq::socket_type::router);
  ConfigureServerSocket(*router_, config_, curve);
  router_->set(zmq::sockopt::maxmsgsize, int64_t{kMaxControlRequestBytes});
  router_->set(zmq::sockopt::sndhwm, 1000);
  data_endpoint_ = BindOrThrow(*pub_, config_.data_endpoint, "publish.data_endpoint", "publish");
  control_endpoint_ =
      BindOrThrow(*router_, config_.control_endpoint, "publish.control_endpoint", "publish");
}

void Publisher::SetInfo(const pb::ServerInfo& info) {
  std::lock_guard<std::mutex> lock(mutex_);
  info_ = info;
  info_.clear_subjects();
  SyncSubjectsLocked();
}

void Publisher::SetSkeleton(const pb::SkeletonDef& def) {
  std::lock_guard<std::mutex> lock(mutex_);
  AddOrReplace(def, &skeletons_);
  SyncSubjectsLocked();
  skeletons_dirty_ = true;
}

bool Publisher::SyncSubjectsLocked() {
  bool same = info_.subjects_size() == static_cast<int>(skeletons_.size());
  for (size_t i = 0; same && i < skeletons_.size(); ++i)
    same = info_.subjects(static_cast<int>(i)) == skeletons_[i].subject();
  if (same) return false;
  info_.clear_subjects();
  for (const pb::SkeletonDef& def : skeletons_) info_.add_subjects(def.subject());
  return true;
}

PublisherCounters Publisher::counters() const {
  std::lock_guard<std::mutex> lock(mutex_);
  return counters_;
}

void Publisher::Start() {
  MOCAP_CHECK(pub_ && !thread_.joinable());
  stop_ = false;
  thread_ = std::thread([this] { Run(); });
}

void Publisher::Stop() {
  if (!thread_.joinable()) return;
  stop_ = true;
  queue_->notifier().Notify();
  thread_.join();
}

void Publisher::Send(std::string_view topic, const google::protobuf::MessageLite& message) {
  wire::EncodeMessage(topic, message, &buffer_);
  // PUB never blocks: a subscriber whose queue is full simply misses this message.
  if (!pub_->send(zmq::buffer(buffer_), zmq::send_flags::dontwait)) {
    std::lock_guard<std::mutex> lock(mutex_);
    ++counters_.send_failures;
  }
}

void Publisher::PublishFrame(std::unique_ptr<OutputFrame> out) {
  const int64_t now = MonotonicNs();
  pb::Frame& frame = out->frame;
  frame.set_publish_time_ns(RealtimeNs());
  pb::StageLatency* latency = frame.mutable_latency();
  latency->set_queue_ns(latency->queue_ns() + (now - out->enqueue_ns));
  const int64_t pipeline_ns = now - out->last_arrival_ns;
  latency->set_pipeline_ns(pipeline_ns);
  if (!out->skeletons.empty() || !out->events.empty()) PublishSubjectChanges(*out);
  Send(wire::kTopicFrame, frame);
  if (tap_ != nullptr) tap_->OnFrame(frame);
  stats_->AddLatency(pipeline_ns);
  stats_->frames_out.fetch_add(1);
  last_sequence_ = frame.sequence();
  {
    std::lock_guard<std::mutex> lock(mutex_);
    ++counters_.frames_sent;
  }
  pool_->Release(std::move(last_frame_));
  last_frame_ = std::move(out);
}

void Publisher::PublishSubjectChanges(OutputFrame& out) {
  bool subjects_changed;
  pb::ServerInfo info;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    for (const pb::SkeletonDef& def : out.skeletons) AddOrReplace(def, &skeletons_);
    for (pb::SubjectEvent& event : out.events) {
      if (event.instance_id() == 0) event.set_instance_id(info_.instance_id());
      if (event.kind() != pb::SubjectEvent::LOST) continue;
      skeletons_.erase(std::remove_if(skeletons_.begin(), skeletons_.end(),
                                      [&](const pb::SkeletonDef& def) {
                                        return def.subject() == event.subject();
                                      }),
                       skeletons_.end());
    }
    subjects_changed = SyncSubjectsLocked();
    if (subjects_changed) info = info_;
  }
  for (const pb::SkeletonDef& def : out.skeletons) {
    Send(wire::SkeletonTopic(def.subject()), def);
    if (tap_ != nullptr) tap_->OnSkeleton(def);
  }
  for (const pb::SubjectEvent& event : out.events) {
    Send(wire::kTopicSubject, event);
    if (tap_ != nullptr) tap_->OnSubjectEvent(event);
  }
  if (subjects_changed) {
    Send(wire::kTopicInfo, info);
    if (tap_ != nullptr) tap_->OnInfo(info);
  }
}

void Publisher::PublishInfoAndSkeletons() {
  pb::ServerInfo info;
  std::vector<pb::SkeletonDef> skeletons;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    info = info_;
    skeletons = skeletons_;
    skeletons_dirty_ = false;
  }
  Send(wire::kTopicInfo, info);
  for (const pb::SkeletonDef& def : skeletons) Send(wire::SkeletonTopic(def.subject()), def);
}

void Publisher::PublishHeartbeat() {
  pb::Heartbeat heartbeat;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    heartbeat.set_instance_id(info_.instance_id());
  }
  heartbeat.set_last_sequence(last_sequence_.load());
  heartbeat.set_server_time_ns(RealtimeNs());
  heartbeat.set_fps_out(stats_->Stats().fps_out());
  if (handler_ != nullptr) heartbeat.set_recording(handler_->GetStatus().recording().active());
  Send(wire::kTopicHeartbeat, heartbeat);
}

void Publisher::HandleControl() {
  std::vector<zmq::message_t> parts;
  for (;;) {
    parts.clear();
    zmq::message_t part;
    if (!router_->recv(part, zmq::recv_flags::dontwait)) return;
    const int64_t receive_ns = RealtimeNs();
    parts.push_back(std::move(part));
    while (parts.back().more()) {
      zmq::message_t next;
      if (!router_->recv(next, zmq::recv_flags::none)) break;
      parts.push_back(std::move(next));
    }
    {
      std::lock_guard<std::mutex> lock(mutex_);
      ++counters_.control_requests;
    }
    // [identity][optional envelope up to an empty frame (REQ)][request]
    if (parts.size() < 2) continue;
    const zmq::message_t& payload = parts.back();
    pb::ControlRequest request;
    pb::ControlReply reply;
    if (!request.ParseFromArray(payload.data(), static_cast<int>(payload.size()))) {
      std::lock_guard<std::mutex> lock(mutex_);
      ++counters_.bad_control_requests;
      reply.set_ok(false);
      reply.set_error("malformed ControlRequest");
    } else {
      reply.set_request_id(request.request_id());
      reply.set_ok(true);
      std::string error;
      switch (request.command_case()) {
        case pb::ControlRequest::kSnapshot: {
          pb::Snapshot* snapshot = reply.mutable_snapshot();
          std::lock_guard<std::mutex> lock(mutex_);
          *snapshot->mutable_info() = info_;
          for (const pb::SkeletonDef& def : skeletons_) *snapshot->add_skeletons() = def;
          if (last_frame_) {
            *snapshot->mutable_last_frame() = last_frame_->frame;
            snapshot->set_sequence(last_frame_->frame.sequence());
          }
          break;
        }
        case pb::ControlRequest::kTimeSync: {
          pb::TimeSyncReply* ts = reply.mutable_time_sync();
          ts->set_client_send_time_ns(request.time_sync().client_send_time_ns());
          ts->set_server_receive_time_ns(receive_ns);
          break;
        }
        case pb::ControlRequest::kStartRecording:
          if (!handler_->StartRecording(request.start_recording().path(), reply.mutable_recording(),
                                        &error)) {
            reply.set_ok(false);
            reply.set_error(error);
          }
          break;
        case pb::ControlRequest::kStopRecording:
          if (!handler_->StopRecording(reply.mutable_recording(), &error)) {
            reply.set_ok(false);
            reply.set_error(error);
          }
          break;
        case pb::ControlRequest::kStatus: {
          pb::Status* status = reply.mutable_status();
          *status = handler_->GetStatus();
          status->set_last_sequence(last_sequence_.load());
          std::lock_guard<std::mutex> lock(mutex_);
          *status->mutable_info()->mutable_subjects() = info_.subjects();
          break;
        }
        case pb::ControlRequest::COMMAND_NOT_SET: {
          std::lock_guard<std::mutex> lock(mutex_);
          ++counters_.bad_control_requests;
          reply.set_ok(false);
          reply.set_error("ControlRequest without a command (or one this server does not know)");
          break;
        }
      }
    }
    if (reply.has_time_sync()) reply.mutable_time_sync()->set_server_send_time_ns(RealtimeNs());
    const std::string bytes = reply.SerializeAsString();
    for (size_t i = 0; i + 1 < parts.size(); ++i) {
      router_->send(parts[i], zmq::send_flags::sndmore | zmq::send_flags::dontwait);
    }
    router_->send(zmq::buffer(bytes), zmq::send_flags::dontwait);
  }
}

void Publisher::Run() {
  const int64_t heartbeat_ns = static_cast<int64_t>(config_.heartbeat_interval_s * kNsPerS);
  const int64_t info_ns = static_cast<int64_t>(config_.info_interval_s * kNsPerS);
  const bool log_stats = logging_.stats_interval_s > 0;
  const int64_t stats_ns =
      static_cast<int64_t>((log_stats ? logging_.stats_interval_s : 5.0) * kNsPerS);
  int64_t now = MonotonicNs();
  int64_t next_heartbeat = now, next_info = now, next_stats = now + stats_ns;
  stats_->CloseInterval(now);
  while (!stop_) {
    now = MonotonicNs();
    bool dirty;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      dirty = skeletons_dirty_;
    }
    if (now >= next_info || dirty) {
      PublishInfoAndSkeletons();
      if (now >= next_info) next_info = now + info_ns;
    }
    if (now >= next_heartbeat) {
      PublishHeartbeat();
      next_heartbeat = now + heartbeat_ns;
    }
    if (now >= next_stats) {
      stats_->CloseInterval(now);
      if (log_stats) spdlog::info("{}", stats_->StatsLine());
      next_stats = now + stats_ns;
    }
    const int64_t next = std::min({next_heartbeat, next_info, next_stats});
    const long wait_ms =
        std::max<long>(0, static_cast<long>((next - now + kNsPerMs - 1) / kNsPerMs));
    zmq::pollitem_t items[] = {{router_->handle(), 0, ZMQ_POLLIN, 0},
                               {nullptr, queue_->notifier().fd(), ZMQ_POLLIN, 0}};
    zmq::poll(items, 2, std::chrono::milliseconds(wait_ms));
    if (items[1].revents & ZMQ_POLLIN) queue_->notifier().Drain();
    while (auto frame = queue_->TryPop()) PublishFrame(std::move(*frame));
    if (items[0].revents & ZMQ_POLLIN) HandleControl();
  }
  while (auto frame = queue_->TryPop()) PublishFrame(std::move(*frame));
}

}  // namespace mocap
