// The per-frame work of the processing thread, as a plain class so the daemon, replay and
// tests drive it alike: input events in (in arrival order, each with the clock it is
// processed at), output frames out:
//
//   camera frames -> FrameAssembler -> Triangulator -> IK -> PoseFilter -> pb::Frame
//   poses (bvh source) -----------------------------------> PoseFilter -> pb::Frame
//
// Deterministic: the same events at the same clock values give the same frames, whatever
// thread runs it and however fast. Time only enters through the clock values the caller passes
// (never the wall clock, except for the latency figures, which are not part of the pose).
#pragma once

#include <Eigen/Geometry>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "capture/calibration.h"
#include "capture/frame_assembler.h"
#include "ik/keypoint_map.h"
#include "ik/skeleton.h"
#include "service/config.h"
#include "service/sources/input_event.h"
#include "service/pipeline/output_frame.h"
#include "service/pipeline/pose_filter.h"
#include "service/output/skeleton_wire.h"
#include "service/pipeline/stats.h"

namespace mocap {

class IkStage;
class Triangulator;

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
  // Camera input (null for the bvh source): the rig, the keypoint map (its layout is the
  // detectors'), and the stage options.
  const Rig* rig = nullptr;
  const KeypointMap* keypoint_map = nullptr;
  std::string assembly = "frame_number";
  double assembly_timeout_frames = 1.5;
  bool assembly_adaptive_timeout = true;
  double assembly_min_timeout_ms = 1.0;
  int assembly_max_pending = 16;
  TriangulationConfig triangulation;
  IkConfig ik;
  // The skeleton's rest pose (its file's first frame; empty: zero rotations): where the IK
  // starts, and what it keeps where the keypoints leave a rotation free (e.g. the twist of
  // the spine between the hips and the shoulders), so the joint angles look like the motion
  // the denoiser was trained on.
  std::vector<double> rest_channels;
};

class Processor {
 public:
  // `acquire` hands out a recycled OutputFrame, `emit` takes a finished one. Throws InputError
  // when a stage cannot be built from the setup.
  Processor(const ProcessorSetup& setup, PipelineStatsCollector* stats, FrameSource acquire,
            FrameSink emit);
  ~Processor();

  // Processes one event at `clock_ns` (never decreasing between calls).
  void Process(const InputEvent& event, int64_t clock_ns);
  // Lets time pass without input: camera sets whose timeout passed go out. Only call it with
  // a clock no later than the arrival of any event not processed yet.
  void Tick(int64_t clock_ns);
  // The input ended: emits what is still held back (pending camera sets, lookahead).
  void Flush();

  uint64_t sequence() const { return sequence_; }
  int lookahead() const { return filter_->lookahead(); }
  const std::string& filter_name() const { return filter_name_; }
  // When the oldest pending camera set times out (for the caller's idle wake-ups).
  std::optional<int64_t> NextDeadline() const;

 private:
  // What is known about a frame while it waits in the filter.
  struct Meta {
    int64_t frame_number = 0;
    int64_t capture_time_ns = 0;
    int64_t last_received_ns = 0;  // monotonic, for latency figures
    int64_t ready_ns = 0;          // monotonic when the solve finished
    int64_t assembly_ns = 0, triangulate_ns = 0, ik_ns = 0;
    uint32_t views = 0;
    float reprojection_error_px = 0, ik_cost = 0;
    pb::TrackingState tracking = pb::TRACKING_OK;
    std::vector<float> joint_confidence;
  };

  void DrainAssembler(int64_t clock_ns);
  void ProcessSet(const FrameSet& set, int64_t clock_ns);
  void PushPose(const Meta& meta, const double* channels, bool reset);
  void EmitFiltered(const double* channels, bool valid, int64_t index, int64_t filter_ns);
  Meta& NextMeta();

  ProcessorSetup setup_;
  PipelineStatsCollector* stats_;
  FrameSource acquire_;
  FrameSink emit_;
  std::unique_ptr<PoseFilter> filter_;
  std::string filter_name_;
  uint64_t filter_dropped_ = 0;  // frames a filter reset discarded (never published)
  PoseEncoder encoder_;
  std::vector<double> filtered_;
  std::vector<Meta> ring_;  // metadata of frames held by the filter, FIFO
  size_t ring_head_ = 0, ring_size_ = 0;
  int64_t ring_head_index_ = 0;  // filter input index of ring_[ring_head_]
  int64_t inputs_ = 0;           // frames pushed into the filter
  uint64_t sequence_ = 0;
  uint32_t skeleton_revision_ = 1;

  // Camera path.
  std::unique_ptr<FrameAssembler> assembler_;
  std::unique_ptr<Triangulator> triangulator_;
  std::unique_ptr<IkStage> ik_;
  AssemblerStats assembler_seen_;  // counts already added to stats_
  FrameSet set_;
  KeypointFrame3D points_;
  std::vector<Eigen::Vector3d> keypoints_m_;
  std::vector<double> weights_;
  std::vector<double> channels_;
  std::vector<std::vector<int>> joint_keypoints_;  // per joint: keypoints bound in its subtree
  int bound_keypoints_ = 0;
  int64_t received_minus_clock_ns_ = 0;
  bool tracking_ = false;
};

}  // namespace mocap
