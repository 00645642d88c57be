// Pipeline statistics shared by the daemon's threads: counters since start (atomics), and
// per-interval figures (fps in/out, latency p50/p99, mean reprojection error, IK cost) that the
// publisher thread closes every stats interval and logs as the stats line.
#pragma once

#include <atomic>
#include <cstdint>
#include <mutex>
#include <string>
#include <vector>

#include "mocap.pb.h"

namespace mocap {

// p-th percentile (0..100) of `samples` by nearest rank; reorders them. 0 when empty.
int64_t Percentile(std::vector<int64_t>* samples, double p);

class PipelineStatsCollector {
 public:
  explicit PipelineStatsCollector(size_t max_latency_samples = 1 << 16);

  // Camera bookkeeping: register the cameras once, before the threads start.
  int RegisterCamera(const std::string& name);
  int CameraIndex(const std::string& name) const;  // -1 when unknown
  int num_cameras() const { return static_cast<int>(cameras_.size()); }
  void CameraFrame(int camera, int64_t arrival_ns);  // a valid frame arrived
  void CameraUsed(int camera);                       // it went into a triangulation

  // Counters, bumped by whichever thread sees the event.
  std::atomic<uint64_t> camera_frames{0};  // valid per-camera frames accepted
  std::atomic<uint64_t> sets{0};           // camera sets (or poses) processed
  std::atomic<uint64_t> frames_out{0};     // frames published
  std::atomic<uint64_t> malformed{0};
  std::atomic<uint64_t> oversized{0};
  std::atomic<uint64_t> wrong_layout{0};
  std::atomic<uint64_t> invalid{0};
  std::atomic<uint64_t> incomplete_sets{0};
  std::atomic<uint64_t> late_frames{0};
  std::atomic<uint64_t> duplicate_frames{0};  // the assembler's: a camera twice in a set
  std::atomic<uint64_t> overflow_frames{0};   // the assembler's: no room for a new set
  std::atomic<uint64_t> ik_failures{0};
  std::atomic<uint64_t> ik_outliers{0};  // keypoints the IK dropped as outliers (ik.outlier_m)
  std::atomic<uint64_t> input_queue_drops{0};
  std::atomic<uint64_t> output_queue_drops{0};

  void AddSolve(double reprojection_error_px, double ik_cost);
  void AddLatency(int64_t pipeline_ns);

  // Ends the current interval at `now_ns` (monotonic): its rates and percentiles become
  // what Stats() reports until the next call.
  void CloseInterval(int64_t now_ns);
  // Counters, and the rates of the last closed interval (of the current one, measured up to
  // `now_ns`, while none has closed yet).
  pb::PipelineStats Stats(int64_t now_ns = -1) const;
  // Camera states at `now_ns`; active = a frame within `active_window_ns`.
  std::vector<pb::CameraStatus> Cameras(int64_t now_ns, int64_t active_window_ns) const;
  // One line for the log: "fps in 30.0 out 30.0 | drops in 0 out 0 | latency p50 1.2 ms ...".
  // `now_ns` as in Stats().
  std::string StatsLine(int64_t now_ns = -1) const;

 private:
  struct Camera {
    std::string name;
    uint64_t frames = 0;
    uint64_t used = 0;
    int64_t last_arrival_ns = -1;
  };

  mutable std::mutex mutex_;
  std::vector<Camera> cameras_;
  std::vector<int64_t> latencies_;
  size_t max_latency_samples_;
  // Sums and counts of the finite values only (a non-finite one is no measurement).
  double reprojection_sum_ = 0, ik_cost_sum_ = 0;
  uint64_t reprojections_ = 0, ik_costs_ = 0;
  // Interval bookkeeping.
  int64_t interval_start_ns_ = -1;
  uint64_t sets_at_start_ = 0, frames_out_at_start_ = 0;
  pb::PipelineStats closed_;  // rates and percentiles of the last closed interval
  bool any_closed_ = false;
};

}  // namespace mocap
