// The publisher thread: owns the PUB socket (topics info, skeleton/<subject>, subject, frame,
// heartbeat) and the ROUTER control socket (snapshot, time sync, recording, status), both
// served from one thread that waits in zmq::poll on the ROUTER and the output queue.
#pragma once

#include <atomic>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "mocap.pb.h"
#include "service/bounded_queue.h"
#include "service/clients/cpp/curve_keys.h"
#include "service/config.h"
#include "service/output/frame_tap.h"
#include "service/pipeline/output_frame.h"
#include "service/pipeline/stats.h"

namespace zmq {
class context_t;
class socket_t;
}  // namespace zmq

namespace mocap {

using OutputQueue = BoundedQueue<std::unique_ptr<OutputFrame>>;
using OutputPool = ObjectPool<OutputFrame>;

// What the control socket needs from the rest of the daemon. Called on the publisher thread.
class ControlHandler {
 public:
  virtual ~ControlHandler() = default;
  // Fills everything but last_sequence (the publisher knows it).
  virtual pb::Status GetStatus() = 0;
  // path "" = configured directory and naming. False + *error when it cannot.
  virtual bool StartRecording(const std::string& path, pb::RecordingStatus* status,
                              std::string* error) = 0;
  virtual bool StopRecording(pb::RecordingStatus* status, std::string* error) = 0;
};

struct PublisherCounters {
  uint64_t frames_sent = 0;
  uint64_t send_failures = 0;
  uint64_t control_requests = 0;
  uint64_t bad_control_requests = 0;
};

class Publisher {
 public:
  Publisher(zmq::context_t& context, const PublishConfig& config, const LoggingConfig& logging,
            PipelineStatsCollector* stats, ControlHandler* handler, OutputQueue* queue,
            OutputPool* pool);
  ~Publisher();

  // Reads the CURVE key (InputError naming publish.curve.secret_key_file when it cannot).
  // Binds both sockets on the calling thread; throws InputError naming publish.data_endpoint /
  // publish.control_endpoint when it cannot.
  void Bind();
  // Endpoints as bound (a "*" port resolved to the one the system chose).
  const std::string& data_endpoint() const { return data_endpoint_; }
  const std::string& control_endpoint() const { return control_endpoint_; }

  // ServerInfo.subjects is not taken from `info`: it always lists the subjects of the current
  // definition set (SetSkeleton and the frames' changes), in the order they were added.
  void SetInfo(const pb::ServerInfo& info);
  // Adds or replaces a subject's definition; published at once and every info interval.
  void SetSkeleton(const pb::SkeletonDef& def);

  // A frame from the queue goes out as: each of OutputFrame::skeletons on "skeleton/<subject>"
  // (added to or replacing the definition set), each of OutputFrame::events on "subject" (a
  // LOST subject leaves the set; an event without an instance id gets the server's), ServerInfo
  // on "info" when its subjects changed, then the Frame. The snapshot (ServerInfo, the
  // definition set, the last Frame) and the periodic re-publish follow the set.

  // Shown every frame right after it is sent (nullptr: none). Set before Start.
  void SetFrameTap(FrameTap* tap) { tap_ = tap; }

  void Start();
  // Publishes what is left in the queue, then stops the thread.
  void Stop();

  uint64_t last_sequence() const { return last_sequence_.load(); }
  PublisherCounters counters() const;

 private:
  void Run();
  void PublishFrame(std::unique_ptr<OutputFrame> frame);
  void PublishSubjectChanges(OutputFrame& out);
  void PublishInfoAndSkeletons();
  // The set's subject names into info_.subjects; true when they changed. Under mutex_.
  bool SyncSubjectsLocked();
  void PublishHeartbeat();
  void HandleControl();
  void Send(std::string_view topic, const google::protobuf::MessageLite& message);

  zmq::context_t& context_;
  PublishConfig config_;
  LoggingConfig logging_;
  PipelineStatsCollector* stats_;
  ControlHandler* handler_;
  OutputQueue* queue_;
  OutputPool* pool_;
  FrameTap* tap_ = nullptr;
  std::unique_ptr<CurveKeyPair> curve_;  // when binding with CURVE
  std::unique_ptr<zmq::socket_t> pub_;
  std::unique_ptr<zmq::socket_t> router_;
  std::string data_endpoint_, control_endpoint_;

  mutable std::mutex mutex_;  // guards info_, skeletons_, skeletons_dirty_, counters_
  pb::ServerInfo info_;
  std::vector<pb::SkeletonDef> skeletons_;
  bool skeletons_dirty_ = false;
  PublisherCounters counters_;

  std::unique_ptr<OutputFrame> last_frame_;  // publisher thread only
  std::atomic<uint64_t> last_sequence_{0};
  std::string buffer_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

}  // namespace mocap
