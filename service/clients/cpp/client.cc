#include "service/clients/cpp/client.h"

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <vector>
#include <zmq.hpp>

#include "service/clients/cpp/curve_keys.h"
#include "service/clients/cpp/wire.h"

namespace mocap {
namespace {

int64_t NowNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

int64_t RealNowNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::system_clock::now().time_since_epoch())
      .count();
}

constexpr int64_t kMs = 1000000;
constexpr int64_t kNsPerSecond = 1000 * kMs;

// zmq::poll on the data and control sockets; false when a signal interrupted the wait (cppzmq
// throws on EINTR, which would turn a caller's Ctrl-C handler into an error).
bool PollSockets(zmq::socket_t& sub, zmq::socket_t& dealer, int64_t wait_ms) {
  zmq::pollitem_t items[] = {{sub.handle(), 0, ZMQ_POLLIN, 0}, {dealer.handle(), 0, ZMQ_POLLIN, 0}};
  try {
    zmq::poll(items, 2, std::chrono::milliseconds(std::max<int64_t>(1, wait_ms)));
  } catch (const zmq::error_t& e) {
    if (e.num() == EINTR) return false;
    throw;
  }
  return true;
}

ClientEvent MakeEvent(ClientEvent::Kind kind) {
  ClientEvent event;
  event.kind = kind;
  return event;
}

void ConfigureSocket(zmq::socket_t& socket, const ClientOptions& options,
                     const CurveKeyPair& client_keys) {
  socket.set(zmq::sockopt::linger, 0);
  socket.set(zmq::sockopt::reconnect_ivl, 100);
  socket.set(zmq::sockopt::reconnect_ivl_max, 2000);
  socket.set(zmq::sockopt::heartbeat_ivl, 1000);
  socket.set(zmq::sockopt::heartbeat_timeout, 3000);
  socket.set(zmq::sockopt::heartbeat_ttl, 3000);
  if (!options.server_public_key.empty()) {
    socket.set(zmq::sockopt::curve_serverkey, options.server_public_key);
    socket.set(zmq::sockopt::curve_publickey, client_keys.public_key);
    socket.set(zmq::sockopt::curve_secretkey, client_keys.secret_key);
  }
}

}  // namespace

Client::Client(ClientOptions options, zmq::context_t* context) : options_(std::move(options)) {
  if (context == nullptr) {
    own_context_ = std::make_unique<zmq::context_t>(1);
    context = own_context_.get();
  }
  context_ = context;
  if (!options_.server_public_key.empty() && options_.client_secret_key.empty()) {
    const CurveKeyPair keys = GenerateCurveKeyPair();
    options_.client_public_key = keys.public_key;
    options_.client_secret_key = keys.secret_key;
  }
  Connect();
  WantSnapshot();
}

Client::~Client() = default;

const pb::SkeletonDef* Client::skeleton(const std::string& subject) const {
  auto it = skeletons_.find(subject);
  return it == skeletons_.end() ? nullptr : &it->second;
}

void Client::Connect() {
  const CurveKeyPair keys{options_.client_public_key, options_.client_secret_key};
  sub_ = std::make_unique<zmq::socket_t>(*context_, zmq::socket_type::sub);
  ConfigureSocket(*sub_, options_, keys);
  sub_->set(zmq::sockopt::rcvhwm, options_.receive_hwm);
  sub_->set(zmq::sockopt::subscribe, "");
  sub_->connect(options_.data_endpoint);
  dealer_ = std::make_unique<zmq::socket_t>(*context_, zmq::socket_type::dealer);
  ConfigureSocket(*dealer_, options_, keys);
  dealer_->connect(options_.control_endpoint);
  last_message_ns_ = connected_ns_ = NowNs();
  sub_live_ = false;
}

void Client::SendSnapshotRequest() {
  pb::ControlRequest request;
  request.set_request_id(next_request_id_++);
  request.mutable_snapshot();
  const std::string bytes = request.SerializeAsString();
  dealer_->send(zmq::buffer(bytes), zmq::send_flags::dontwait);
  snapshot_request_id_ = request.request_id();
  snapshot_sent_ns_ = NowNs();
}

std::optional<ClientEvent> Client::Next(int timeout_ms) {
  const int64_t deadline = NowNs() + static_cast<int64_t>(timeout_ms) * kMs;
  for (;;) {
    if (!events_.empty()) {
      ClientEvent event = std::move(events_.front());
      events_.pop_front();
      if (event.kind == ClientEvent::kFrame) {
        current_ = std::move(ready_frames_.front());
        ready_frames_.pop_front();
        event.frame = &current_;
      }
      return event;
    }
    const int64_t now = NowNs();
    if (!silent_ && now - last_message_ns_ > options_.silence_timeout_ms * kMs) {
      // The server is gone or the network is: start over with fresh sockets.
      silent_ = true;
      synced_ = false;
      ++counters_.reconnects;
      Connect();
      WantSnapshot();
      events_.push_back(MakeEvent(ClientEvent::kSilent));
      continue;
    }
    if (snapshot_wanted_ && (sub_live_ || now - connected_ns_ > kNsPerSecond)) {
      snapshot_wanted_ = false;
      SendSnapshotRequest();
    }
    if (snapshot_request_id_ != 0 && now - snapshot_sent_ns_ > options_.request_timeout_ms * kMs) {
      // Lazy Pirate: a fresh DEALER, so a reply to the old request cannot confuse us.
      dealer_ = std::make_unique<zmq::socket_t>(*context_, zmq::socket_type::dealer);
      ConfigureSocket(*dealer_, options_, {options_.client_public_key, options_.client_secret_key});
      dealer_->connect(options_.control_endpoint);
      SendSnapshotRequest();
    }
    if (now >= deadline) return std::nullopt;

    int64_t wait_ns = deadline - now;
    wait_ns = std::min<int64_t>(wait_ns, options_.request_timeout_ms * kMs);
    if (!PollSockets(*sub_, *dealer_, wait_ns / kMs)) return std::nullopt;  // a signal
    zmq::message_t message;
    while (sub_->recv(message, zmq::recv_flags::dontwait))
      HandleData(message.data(), message.size());
    while (dealer_->recv(message, zmq::recv_flags::dontwait)) {
      if (message.more()) continue;  // only DEALER envelopes we did not send; keep the last part
      HandleControl(message.data(), message.size());
    }
  }
}

void Client::HandleData(const void* data, size_t size) {
  last_message_ns_ = NowNs();
  sub_live_ = true;
  silent_ = false;
  const auto view = wire::SplitMessage(data, size);
  if (!view) {
    ++counters_.malformed;
    return;
  }
  const std::string_view payload = view->payload;
  if (view->topic == wire::kTopicFrame) {
    pb::Frame frame;
    if (!frame.ParseFromArray(payload.data(), static_cast<int>(payload.size()))) {
      ++counters_.malformed;
      return;
    }
    HandleFrame(std::move(frame));
  } else if (view->topic == wire::kTopicHeartbeat) {
    pb::Heartbeat heartbeat;
    if (!heartbeat.ParseFromArray(payload.data(), static_cast<int>(payload.size()))) {
      ++counters_.malformed;
      return;
    }
    ++counters_.heartbeats;
    NoticeInstance(heartbeat.instance_id());
    events_.push_back(MakeEvent(ClientEvent::kHeartbeat));
  } else if (view->topic == wire::kTopicInfo) {
    pb::ServerInfo info;
    if (!info.ParseFromArray(payload.data(), static_cast<int>(payload.size()))) {
      ++counters_.malformed;
      return;
    }
    NoticeInstance(info.instance_id());
    if (synced_ && info.instance_id() == instance_id_) {
      info_ = std::move(info);
      PruneSkeletons();
    }
  } else if (view->topic == wire::kTopicSubject) {
    pb::SubjectEvent event;
    if (!event.ParseFromArray(payload.data(), static_cast<int>(payload.size()))) {
      ++counters_.malformed;
      return;
    }
    HandleSubjectEvent(std::move(event));
  } else if (view->topic.substr(0, wire::kTopicSkeletonPrefix.size()) ==
             wire::kTopicSkeletonPrefix) {
    pb::SkeletonDef def;
    if (!def.ParseFromArray(payload.data(), static_cast<int>(payload.size()))) {
      ++counters_.malformed;
      return;
    }
    if (!synced_) return;  // the snapshot will carry it
    auto it = skeletons_.find(def.subject());
    if (it != skeletons_.end() && it->second.SerializeAsString() == def.SerializeAsString()) return;
    const std::string subject = def.subject();
    skeletons_[subject] = std::move(def);
    ClientEvent event = MakeEvent(ClientEvent::kSkeleton);
    event.subject = subject;
    events_.push_back(std::move(event));
  }
  // Unknown topics are a newer server's business: ignored.
}

void Client::HandleSubjectEvent(pb::SubjectEvent&& event) {
  NoticeInstance(event.instance_id());
  // Before the snapshot, the snapshot will say who is tracked; an old instance's is stale.
  if (!synced_ || (event.instance_id() != 0 && event.instance_id() != instance_id_)) return;
  if (event.kind() == pb::SubjectEvent::LOST) skeletons_.erase(event.subject());
  ++counters_.subject_events;
  ClientEvent out = MakeEvent(ClientEvent::kSubject);
  out.subject = event.subject();
  out.subject_event = std::move(event);
  events_.push_back(std::move(out));
}

void Client::PruneSkeletons() {
  for (auto it = skeletons_.begin(); it != skeletons_.end();) {
    const bool listed = std::find(info_.subjects().begin(), info_.subjects().end(), it->first) !=
                        info_.subjects().end();
    it = listed ? std::next(it) : skeletons_.erase(it);
  }
}

void Client::NoticeInstance(uint64_t instance_id) {
  if (instance_id == 0 || instance_id_ == 0 || instance_id == instance_id_) return;
  if (std::find(retired_.begin(), retired_.end(), instance_id) != retired_.end()) return;
  // Another daemon answers on these endpoints: what we knew belongs to the old one.
  ++counters_.restarts;
  retired_.push_back(instance_id_);
  if (retired_.size() > 8) retired_.pop_front();
  instance_id_ = instance_id;
  synced_ = false;
  skeletons_.clear();
  last_frame_.Clear();
  held_.clear();
  events_.push_back(MakeEvent(ClientEvent::kRestart));
  SendSnapshotRequest();
}

void Client::HandleFrame(pb::Frame&& frame) {
  NoticeInstance(frame.instance_id());
  if (!synced_) {
    held_.push_back(std::move(frame));
    if (held_.size() > options_.max_buffered_frames) held_.pop_front();
    return;
  }
  DeliverFrame(std::move(frame));
}

void Client::DeliverFrame(pb::Frame&& frame) {
  const uint64_t last = last_frame_.sequence();
  if (frame.instance_id() != instance_id_ || frame.sequence() <= last) {
    ++counters_.stale_frames;
    return;
  }
  const uint64_t missed = frame.sequence() - last - 1;
  if (missed > 0) {
    ++counters_.gaps;
    counters_.missed_frames += missed;
  }
  ++counters_.frames;
  last_frame_ = frame;
  ready_frames_.push_back(std::move(frame));
  ClientEvent event = MakeEvent(ClientEvent::kFrame);
  event.missed_before = missed;
  events_.push_back(std::move(event));
}

void Client::HandleControl(const void* data, size_t size) {
  pb::ControlReply reply;
  if (!reply.ParseFromArray(data, static_cast<int>(size))) {
    ++counters_.malformed;
    return;
  }
  last_message_ns_ = NowNs();
  if (reply.request_id() != snapshot_request_id_ || !reply.has_snapshot()) {
    replies_.push_back(std::move(reply));
    if (replies_.size() > 16) replies_.pop_front();
    return;
  }
  snapshot_request_id_ = 0;
  pb::Snapshot* snapshot = reply.mutable_snapshot();
  info_ = snapshot->info();
  instance_id_ = info_.instance_id();
  skeletons_.clear();
  for (const pb::SkeletonDef& def : snapshot->skeletons()) skeletons_[def.subject()] = def;
  last_frame_.Clear();
  if (snapshot->has_last_frame()) last_frame_ = snapshot->last_frame();
  last_frame_.set_sequence(snapshot->sequence());
  synced_ = true;
  ++counters_.snapshots;
  events_.push_back(MakeEvent(ClientEvent::kSynced));
  std::deque<pb::Frame> held;
  held.swap(held_);
  for (pb::Frame& frame : held) DeliverFrame(std::move(frame));
}

std::optional<pb::ControlReply> Client::Request(pb::ControlRequest request, int timeout_ms) {
  request.set_request_id(next_request_id_++);
  const std::string bytes = request.SerializeAsString();
  dealer_->send(zmq::buffer(bytes), zmq::send_flags::dontwait);
  return WaitReply(request.request_id(), timeout_ms);
}

std::optional<pb::ControlReply> Client::WaitReply(uint64_t request_id, int timeout_ms) {
  const int64_t deadline = NowNs() + static_cast<int64_t>(timeout_ms) * kMs;
  for (;;) {
    for (auto it = replies_.begin(); it != replies_.end(); ++it) {
      if (it->request_id() == request_id) {
        pb::ControlReply reply = std::move(*it);
        replies_.erase(it);
        return reply;
      }
    }
    const int64_t now = NowNs();
    if (now >= deadline) return std::nullopt;
    PollSockets(*sub_, *dealer_, (deadline - now) / kMs);  // interrupted: the deadline decides
    zmq::message_t message;
    while (sub_->recv(message, zmq::recv_flags::dontwait))
      HandleData(message.data(), message.size());
    while (dealer_->recv(message, zmq::recv_flags::dontwait)) {
      if (message.more()) continue;
      HandleControl(message.data(), message.size());
    }
  }
}

std::optional<pb::Status> Client::Status(int timeout_ms) {
  pb::ControlRequest request;
  request.mutable_status();
  auto reply = Request(std::move(request), timeout_ms);
  if (!reply || !reply->has_status()) return std::nullopt;
  return reply->status();
}

bool Client::SyncClock(int rounds, int timeout_ms) {
  bool any = false;
  int64_t best_rtt = 0;
  for (int i = 0; i < rounds; ++i) {
    pb::ControlRequest request;
    const int64_t t0 = RealNowNs();
    request.mutable_time_sync()->set_client_send_time_ns(t0);
    auto reply = Request(std::move(request), timeout_ms);
    const int64_t t3 = RealNowNs();
    if (!reply || !reply->has_time_sync()) continue;
    const pb::TimeSyncReply& ts = reply->time_sync();
    const int64_t t1 = ts.server_receive_time_ns(), t2 = ts.server_send_time_ns();
    const int64_t rtt = (t3 - t0) - (t2 - t1);
    if (!any || rtt < best_rtt) {
      best_rtt = rtt;
      clock_offset_ns_ = ((t1 - t0) + (t2 - t3)) / 2;
      any = true;
    }
  }
  return any;
}

}  // namespace mocap
