// mocapd assembled from a Config: one source thread -> bounded input queue -> processing
// thread (assembly, triangulation, IK, filter) -> bounded output queue -> publisher thread
// (PUB + ROUTER), with the recorder thread writing session files on the side.
//
//   Daemon daemon(LoadConfig("mocapd.yaml"));   // throws InputError naming the bad field
//   daemon.Start();                              // binds; throws when an endpoint is taken
//   ... daemon.WaitFinished(...) or a signal ...
//   daemon.Stop();                               // drains, flushes the recording, joins
#pragma once

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <thread>

#include "capture/calibration.h"
#include "ik/keypoint_map.h"
#include "ik/skeleton.h"
#include "mocap.pb.h"
#include "service/config.h"
#include "service/output/publisher.h"
#include "service/sources/source.h"
#include "service/pipeline/stats.h"

namespace zmq {
class context_t;
}

namespace mocap {

class Processor;
struct ProcessorSetup;
class Recorder;
class ReplayVerifier;
class ViewerServer;

class Daemon : public ControlHandler {
 public:
  explicit Daemon(Config config);
  ~Daemon() override;
  Daemon(const Daemon&) = delete;
  Daemon& operator=(const Daemon&) = delete;

  // Binds the sockets (Start does it when not done yet): a caller can connect subscribers before
  // the first frame. Throws InputError naming the endpoint when it is taken.
  void Bind();
  void Start();
  // Idempotent. Stops the source, processes and publishes what was already read, closes the
  // recording, joins every thread.
  void Stop();
  // True once a finite input (replay, a clip without loop) was read, processed and published.
  bool finished() const { return finished_.load(); }
  // Waits up to timeout_ms for finished(); returns it.
  bool WaitFinished(int64_t timeout_ms);
  // Why the source stopped ("source NAME: what", e.g. a corrupt record in a replayed session):
  // it ended the input, and mocapd exits non-zero. Empty while it runs, or when its input
  // ended as it should. Also in GetStatus().
  std::string source_error() const;

  const std::string& data_endpoint() const;
  const std::string& control_endpoint() const;
  uint64_t instance_id() const { return instance_id_; }
  const Config& config() const { return config_; }
  const Skeleton& skeleton() const { return skeleton_; }
  // The camera rig (empty for the bvh source).
  const Rig& rig() const { return rig_; }
  PipelineStatsCollector& stats() { return stats_; }
  // What the processing stages were built from (its pointers point into this daemon): `mocap
  // bench` builds its own Processor from it, so it measures what mocapd runs.
  const ProcessorSetup& processor_setup() const { return *setup_; }
  // tracking.max_subjects > 1 with camera input: subjects come and go while it runs.
  bool several_people() const {
    return config_.tracking.max_subjects > 1 && config_.input.source != SourceKind::kBvh;
  }
  // Replays (input.source: replay) compare what they produce with the recorded outputs.
  const ReplayVerifier* verifier() const { return verifier_.get(); }
  // The live viewer (nullptr when viewer.listen is "").
  ViewerServer* viewer() { return viewer_.get(); }

  // ControlHandler (also callable from any thread).
  pb::Status GetStatus() override;
  bool StartRecording(const std::string& path, pb::RecordingStatus* status,
                      std::string* error) override;
  bool StopRecording(pb::RecordingStatus* status, std::string* error) override;

 private:
  void RunProcessing();

  Config config_;
  uint64_t instance_id_;
  int64_t start_mono_ns_ = 0, start_real_ns_ = 0;
  Skeleton skeleton_;
  std::vector<double> rest_channels_;  // the skeleton file's first frame (empty: none)
  double unit_m_ = 0.01;
  Rig rig_;           // as the stages use it: read back from its session-file form
  Rig recorded_rig_;  // as written into session headers
  KeypointMap keypoint_map_;
  std::string keypoint_map_yaml_;
  std::string skeleton_bvh_text_;  // hierarchy as written into session headers
  double fps_ = 30.0;
  pb::ServerInfo info_;
  pb::SkeletonDef skeleton_def_;

  std::unique_ptr<zmq::context_t> context_;
  PipelineStatsCollector stats_;
  std::unique_ptr<InputQueue> input_queue_;
  InputPool input_pool_;
  std::unique_ptr<OutputQueue> output_queue_;
  OutputPool output_pool_;
  std::unique_ptr<Source> source_;
  std::unique_ptr<ProcessorSetup> setup_;
  std::unique_ptr<Processor> processor_;
  std::unique_ptr<Publisher> publisher_;
  std::unique_ptr<Recorder> recorder_;
  std::unique_ptr<ReplayVerifier> verifier_;
  std::unique_ptr<ViewerServer> viewer_;

  std::atomic<bool> stop_source_{false};
  std::atomic<bool> source_done_{false};
  mutable std::mutex source_error_mutex_;
  std::string source_error_;
  std::atomic<bool> finished_{false};
  std::mutex finished_mutex_;
  std::condition_variable finished_cv_;
  std::thread source_thread_, processing_thread_;
  bool bound_ = false, started_ = false;
  std::atomic<bool> stopped_{false};
};

}  // namespace mocap
