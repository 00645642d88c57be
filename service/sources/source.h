// Input sources of the daemon. Each runs on its own thread, turns what it reads into
// InputEvents and pushes them into the input queue: live sources with drop-oldest (fresh data
// wins when processing falls behind), offline ones (replay --fast) blocking so nothing is lost.
#pragma once

#include <atomic>
#include <memory>
#include <string>
#include <vector>

#include "ik/skeleton.h"
#include "service/bounded_queue.h"
#include "service/config.h"
#include "service/sources/input_event.h"
#include "service/pipeline/stats.h"

namespace zmq {
class context_t;
}

namespace mocap {

class Recorder;

using InputQueue = BoundedQueue<std::unique_ptr<InputEvent>>;
using InputPool = ObjectPool<InputEvent>;

struct SourceContext {
  const std::atomic<bool>* stop = nullptr;
  InputQueue* queue = nullptr;
  InputPool* pool = nullptr;
  PipelineStatsCollector* stats = nullptr;
  zmq::context_t* zmq = nullptr;
  Recorder* recorder = nullptr;  // for ground truth (sources that know it)

  // Pushes an event, recycling (and counting) the one a full queue drops.
  void Push(std::unique_ptr<InputEvent> event) const;
  // Pushes an event stamped with the monotonic time as it enters the queue (arrival_ns,
  // received_ns, camera.arrival_time_ns): what live sources do, so the processing thread can
  // let its clock advance safely while the queue is empty.
  void PushNow(std::unique_ptr<InputEvent> event) const;
  bool stopped() const { return stop->load(); }
  // Sleeps until monotonic `deadline_ns` or the stop flag; false when stopped.
  bool SleepUntil(int64_t deadline_ns) const;
};

class Source {
 public:
  virtual ~Source() = default;
  // Reads until the input ends or ctx.stopped(); called on the source thread.
  virtual void Run(const SourceContext& ctx) = 0;
  // Frames per second of the stream, on the pipeline clock (the filter's time step, the frame
  // period of assembly). A clip played at `speed` is a stream of speed x its rate.
  virtual double fps() const = 0;
  // Frames per second published (a replay paced faster or slower than it was recorded).
  virtual double output_rate_hz() const { return fps(); }
  // Camera names (empty for sources without cameras).
  virtual std::vector<std::string> cameras() const { return {}; }
  // Whether the queue should block instead of dropping (offline input, nothing may be lost).
  virtual bool lossless() const { return false; }
  // Whether events carry the monotonic receive time as their clock (so the processing thread
  // may let that clock advance while no input comes); false for simulated or recorded clocks.
  virtual bool wall_clock() const { return !lossless(); }
  virtual std::string name() const = 0;
};

// A BVH clip published pose by pose (input.source: bvh). The clip's skeleton is the skeleton.
class BvhSource : public Source {
 public:
  BvhSource(const BvhInputConfig& config, const Skeleton& skeleton, std::vector<double> values,
            double frame_time_s, int num_frames);
  void Run(const SourceContext& ctx) override;
  double fps() const override { return (config_.realtime ? config_.speed : 1.0) / frame_time_s_; }
  bool lossless() const override { return !config_.realtime; }
  std::string name() const override { return "bvh"; }

 private:
  BvhInputConfig config_;
  int num_channels_;
  std::vector<double> values_;
  double frame_time_s_;
  int num_frames_;
};

}  // namespace mocap
