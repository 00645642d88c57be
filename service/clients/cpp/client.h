// A small C++ client of mocapd: subscribes to the PUB socket, fetches a snapshot from the
// control socket (ZeroMQ guide's Clone pattern), and keeps itself in sync:
//  - gaps: a Frame whose sequence is more than one past the previous one counts the frames
//    missed (the subscriber was too slow, the network dropped, or the server dropped);
//  - restarts: a Frame or Heartbeat with another instance id means a new daemon: the client
//    drops what it knew and fetches a fresh snapshot;
//  - silence: nothing for `silence_timeout_ms` (heartbeats come every second) means the
//    server is gone: the client recreates its sockets and asks again until it answers;
//  - subjects (several people): skeletons() holds the subjects tracked now. A subject that
//    appears brings its definition first (kSkeleton), then kSubject (APPEARED), then frames
//    carrying it; after its last frame comes kSubject (LOST) and its definition is dropped.
//    ServerInfo.subjects (re-sent when it changes) is authoritative: a definition it no longer
//    lists is dropped too (a LOST missed while the snapshot was on its way).
//
//   mocap::Client client({.data_endpoint = "tcp://127.0.0.1:5570"});
//   while (running)
//     if (auto event = client.Next(100); event && event->kind == ClientEvent::kFrame)
//       use(*event->frame, client.skeleton(event->frame->subjects(0).subject()));
//
// Not thread-safe: one thread owns a Client (its ZeroMQ sockets live in that thread).
#pragma once

#include <cstdint>
#include <deque>
#include <map>
#include <memory>
#include <optional>
#include <string>

#include "mocap.pb.h"

namespace zmq {
class context_t;
class socket_t;
}  // namespace zmq

namespace mocap {

struct ClientOptions {
  std::string data_endpoint = "tcp://127.0.0.1:5570";
  std::string control_endpoint = "tcp://127.0.0.1:5571";
  // CURVE: the server's public key (Z85), empty when the server does not use CURVE. The client
  // makes itself a fresh key pair unless one is given.
  std::string server_public_key;
  std::string client_public_key, client_secret_key;
  int receive_hwm = 100;             // messages queued on the SUB socket before ZeroMQ drops
  int silence_timeout_ms = 3000;     // no message at all for this long: reconnect
  int request_timeout_ms = 1000;     // snapshot / control reply timeout (then retry)
  size_t max_buffered_frames = 256;  // frames kept while a snapshot is pending
};

struct ClientEvent {
  enum Kind {
    kSynced,    // a snapshot arrived: info(), skeletons() and last_frame() are set
    kFrame,     // a new Frame (frame points to it until the next call of Next)
    kSkeleton,  // a skeleton definition changed (re-published ones that did not are silent)
    kSubject,   // a subject appeared or was lost (subject_event); skeletons() already follows
    kRestart,   // a new daemon instance was detected; a fresh snapshot is on its way
    kSilent,    // nothing arrived for silence_timeout_ms; the client reconnects
    kHeartbeat,
  };
  Kind kind = kFrame;
  const pb::Frame* frame = nullptr;
  uint64_t missed_before = 0;      // kFrame: frames missing between the previous frame and this one
  std::string subject;             // kSkeleton, kSubject
  pb::SubjectEvent subject_event;  // kSubject
};

struct ClientCounters {
  uint64_t frames = 0;         // frames delivered
  uint64_t missed_frames = 0;  // sum of sequence gaps
  uint64_t gaps = 0;           // times a gap was seen
  uint64_t restarts = 0;       // new instance ids seen
  uint64_t reconnects = 0;     // sockets recreated after silence
  uint64_t snapshots = 0;
  uint64_t malformed = 0;     // messages that failed to parse
  uint64_t stale_frames = 0;  // older than the snapshot or the last frame: dropped
  uint64_t heartbeats = 0;
  uint64_t subject_events = 0;  // kSubject events delivered
};

class Client {
 public:
  // `context` may be shared with other sockets of the process; null: the client makes its own.
  explicit Client(ClientOptions options, zmq::context_t* context = nullptr);
  ~Client();
  Client(const Client&) = delete;
  Client& operator=(const Client&) = delete;

  // Processes what arrived and returns the next event, waiting up to timeout_ms; empty on
  // timeout or when a signal interrupts the wait (so a caller's signal flag is seen). Frames
  // arriving before the first snapshot are held back and delivered after it.
  std::optional<ClientEvent> Next(int timeout_ms);

  bool synced() const { return synced_; }
  const pb::ServerInfo& info() const { return info_; }
  // The subjects tracked now, by name (a lost subject's definition is dropped).
  const std::map<std::string, pb::SkeletonDef>& skeletons() const { return skeletons_; }
  // nullptr when the subject is unknown.
  const pb::SkeletonDef* skeleton(const std::string& subject) const;
  // The last frame delivered (or the snapshot's); sequence 0 when none.
  const pb::Frame& last_frame() const { return last_frame_; }
  const ClientCounters& counters() const { return counters_; }
  // Server realtime clock minus this host's, from the last SyncClock; 0 before.
  int64_t clock_offset_ns() const { return clock_offset_ns_; }

  // Sends a control request and waits for its reply (PUB traffic meanwhile is queued, not
  // lost). Empty on timeout. request_id is filled in.
  std::optional<pb::ControlReply> Request(pb::ControlRequest request, int timeout_ms);
  std::optional<pb::Status> Status(int timeout_ms = 1000);
  // Estimates clock_offset_ns() from `rounds` time-sync round trips (the one with the
  // shortest round trip wins). False when the server did not answer.
  bool SyncClock(int rounds = 5, int timeout_ms = 1000);

 private:
  void Connect();
  void SendSnapshotRequest();
  // Asks for a snapshot as soon as the subscription is known to be live (the first message on
  // the SUB socket, or 1 s after connecting): a snapshot taken earlier could miss the frames
  // published between it and the moment the subscription reached the server.
  void WantSnapshot() { snapshot_wanted_ = true; }
  void HandleData(const void* data, size_t size);
  void HandleControl(const void* data, size_t size);
  void HandleFrame(pb::Frame&& frame);
  void HandleSubjectEvent(pb::SubjectEvent&& event);
  // Drops the definitions ServerInfo.subjects no longer lists.
  void PruneSkeletons();
  void DeliverFrame(pb::Frame&& frame);
  void NoticeInstance(uint64_t instance_id);
  std::optional<pb::ControlReply> WaitReply(uint64_t request_id, int timeout_ms);

  ClientOptions options_;
  std::unique_ptr<zmq::context_t> own_context_;
  zmq::context_t* context_;
  std::unique_ptr<zmq::socket_t> sub_;
  std::unique_ptr<zmq::socket_t> dealer_;

  bool synced_ = false;
  uint64_t snapshot_request_id_ = 0;  // pending snapshot request, 0 when none
  bool snapshot_wanted_ = false;      // to be sent once the SUB socket has received something
  int64_t connected_ns_ = 0;          // when the sockets were (re)made
  bool sub_live_ = false;             // the SUB socket has received something since
  int64_t snapshot_sent_ns_ = 0;
  uint64_t next_request_id_ = 1;
  uint64_t instance_id_ = 0;      // of the server we are synced with (0: none yet)
  std::deque<uint64_t> retired_;  // earlier instances: their stragglers are stale, not restarts
  int64_t last_message_ns_ = 0;
  bool silent_ = false;
  pb::ServerInfo info_;
  std::map<std::string, pb::SkeletonDef> skeletons_;
  pb::Frame last_frame_;
  pb::Frame current_;           // the frame an event points to
  std::deque<pb::Frame> held_;  // frames that came before the snapshot
  std::deque<ClientEvent> events_;
  std::deque<pb::Frame> ready_frames_;    // frames behind queued kFrame events
  std::deque<pb::ControlReply> replies_;  // control replies that came while waiting for another
  ClientCounters counters_;
  int64_t clock_offset_ns_ = 0;
};

}  // namespace mocap
