// The per-frame work of the processing thread, as a plain class so the daemon, replay and
// tests drive it alike: input events in (in arrival order, with the clock they were
// processed at), output frames out. Deterministic: the same events with the same clock values
// give the same frames, whatever thread runs it and however fast.
#pragma once

#include <Eigen/Geometry>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "ik/skeleton.h"
#include "service/config.h"
#include "service/input_event.h"
#include "service/output_frame.h"
#include "service/pose_filter.h"
#include "service/skeleton_wire.h"
#include "service/stats.h"

namespace mocap {

using FrameSink = std::function<void(std::unique_ptr<OutputFrame>)>;
using FrameSource = std::function<std::unique_ptr<OutputFrame>()>;

struct ProcessorSetup {
  const Skeleton* skeleton = nullptr;  // outlives the processor
  double unit_m = 0.01;                // metres per skeleton unit
  std::string subject = "actor";
  Eigen::Quaterniond wire_from_world = Eigen::Quaterniond::Identity();
  double fps = 30.0;
  FilterConfig filter;
  uint64_t instance_id = 0;
};

class Processor {
 public:
  // `acquire` hands out a recycled OutputFrame, `emit` takes a finished one.
  Processor(const ProcessorSetup& setup, PipelineStatsCollector* stats, FrameSource acquire,
            FrameSink emit);

  // Processes one event at `clock_ns` (monotonic, never decreasing between calls).
  void Process(const InputEvent& event, int64_t clock_ns);
  // Lets time pass without input (timeouts of late cameras).
  void Tick(int64_t clock_ns);
  // The input ended: emits what is still held back (lookahead, pending camera sets).
  void Flush(int64_t clock_ns);

  uint64_t sequence() const { return sequence_; }
  int lookahead() const { return filter_->lookahead(); }
  const std::string& filter_name() const { return filter_name_; }

 private:
  // What is known about a frame while it waits in the filter.
  struct Meta {
    int64_t frame_number = 0;
    int64_t capture_time_ns = 0;
    int64_t first_received_ns = 0;  // monotonic, for latency figures
    int64_t last_received_ns = 0;
    int64_t ready_ns = 0;  // monotonic when the solve finished
    int64_t assembly_ns = 0, triangulate_ns = 0, ik_ns = 0;
    uint32_t views = 0;
    float reprojection_error_px = 0, ik_cost = 0;
    bool valid = true;
  };

  void PushPose(const Meta& meta, const double* channels);
  void EmitFiltered(const double* channels, bool valid, int64_t filter_ns);

  ProcessorSetup setup_;
  PipelineStatsCollector* stats_;
  FrameSource acquire_;
  FrameSink emit_;
  std::unique_ptr<PoseFilter> filter_;
  std::string filter_name_;
  PoseEncoder encoder_;
  std::vector<double> filtered_;
  std::vector<Meta> ring_;  // metadata of frames held by the filter, FIFO
  size_t ring_head_ = 0, ring_size_ = 0;
  uint64_t sequence_ = 0;
  uint32_t skeleton_revision_ = 1;
};

}  // namespace mocap
