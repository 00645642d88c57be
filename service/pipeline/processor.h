// The per-frame work of the processing thread, as a plain class so the daemon, replay and
// tests drive it alike: input events in (in arrival order, each with the clock it is
// processed at), output frames out:
//
//   camera frames -> FrameAssembler -> Triangulator -> IK -> PoseFilter -> pb::Frame
//   poses (bvh source) -----------------------------------> PoseFilter -> pb::Frame
//
// Several people (tracking.max_subjects > 1): the PeopleTracker finds and follows them, and
// each subject has its own IK and filter (a SubjectTrack); a frame goes out once every
// subject's filter has let it go, carrying every subject tracked in it, and the subjects that
// appear or are lost come with the frame (OutputFrame.skeletons / events).
//
// Deterministic: the same events at the same clock values give the same frames, whatever
// thread runs it and however fast. Time only enters through the clock values the caller passes
// (never the wall clock, except for the latency figures, which are not part of the pose).
#pragma once

#include <Eigen/Geometry>
#include <cstdint>
#include <functional>
#include <deque>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "capture/calibration.h"
#include "capture/frame_assembler.h"
#include "capture/people_tracker.h"
#include "ik/keypoint_map.h"
#include "ik/skeleton.h"
#include "service/config.h"
#include "service/sources/input_event.h"
#include "service/pipeline/output_frame.h"
#include "service/pipeline/pose_filter.h"
#include "service/output/skeleton_wire.h"
#include "service/pipeline/stats.h"
#include "service/pipeline/subject_track.h"
#include "service/pipeline/worker_pool.h"

namespace mocap {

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
  // Several people when tracking.max_subjects > 1: subjects named tracking.name_prefix + id
  // (subject_1, ...), each with the skeleton's definition (humanoid_bones: per joint).
  TrackingConfig tracking;
  std::vector<std::string> humanoid_bones;
  int subject_threads = 0;  // threads for the subjects' IK solves (0: one per core)
  // Several people, more than one subject thread: a set's solves may go on after Process
  // returns, beside the next set's association (Settle). For input on a recorded or simulated
  // clock, which can come faster than live (replays, the bench: 1.53x on 2 cores instead of
  // 1.45x). Live, the next set is never there yet: off, the solves end before Process returns.
  bool overlap_sets = false;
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
  // The input ended: emits what is still held back (pending camera sets, lookahead). Subjects
  // still tracked are not announced lost (no frame follows their last).
  void Flush();
  // Several people: finishes the subjects' solves still running. With setup.overlap_sets a
  // camera set's solves may go on after Process returns, so that the next set's association
  // runs beside them; its frame then waits for the next set, this call, Tick or Flush. A
  // caller with no input waiting calls it (the daemon does whenever its queue is empty).
  void Settle();
  bool settled() const { return !solves_pending_; }

  uint64_t sequence() const { return sequence_; }
  int lookahead() const { return lookahead_; }
  const std::string& filter_name() const { return filter_name_; }
  // When the oldest pending camera set times out (for the caller's idle wake-ups).
  std::optional<int64_t> NextDeadline() const;

 private:
  // A frame whose subjects' filters have not all let it go yet.
  struct Pending {
    int64_t index = 0;
    std::unique_ptr<OutputFrame> out;
    int64_t assembly_ns = 0, triangulate_ns = 0;
    int64_t ik_ns = 0, filter_ns = 0;  // over its subjects
    int64_t ready_ns = 0;              // monotonic: its last subject's solve finished
    int64_t last_received_ns = 0;      // monotonic: its last camera frame (or pose) received
  };

  void DrainAssembler(int64_t clock_ns);
  void ProcessSet(const FrameSet& set, int64_t clock_ns);
  void ProcessPeople(const FrameSet& set, int64_t clock_ns);
  // When the last view of `set` was received (monotonic; the views carry the pipeline clock,
  // this far from it).
  int64_t LastReceivedNs(const FrameSet& set, int64_t fallback_ns,
                         int64_t received_minus_clock_ns) const;
  // The set buffer the running solves do not read.
  FrameSet& FreeSet();
  // Several people, one set's solves: their tracks (in the tracker's order), the tracker's
  // subjects as they were (when the solves outlive the call) and the set.
  struct SolveBatch {
    std::vector<SubjectTrack*> tracks;
    std::vector<TrackedSubject> subjects;
    const FrameSet* set = nullptr;
    int64_t index = -1;
  };
  // Several people: tracks for the subjects that appeared in the last Update, their first
  // frame `index`, and their definitions (appeared_defs_, before any solve can begin).
  void AddAppeared(int64_t index);
  // Several people: starts the solves of the tracker's subjects on `set` (frame `index`).
  // `early`: queued behind the solves still running, each subject's to begin once its last
  // one is done; otherwise they start now (run to the end without overlap_sets).
  void StartSolves(const FrameSet& set, int64_t clock_ns, int64_t start, int64_t associated,
                   int64_t index, bool early);
  // Solves one subject's IK on `points` (null: not found this frame) into its solved(index).
  // Subjects' solves may run side by side, and beside the hand-over of their last frame's.
  void Solve(SubjectTrack& track, const KeypointFrame3D* points, const FrameSet& set,
             int64_t clock_ns, int64_t start, int64_t triangulated, int64_t index,
             int64_t received_minus_clock_ns);
  // Pushes the pose solved for frame `index` into the subject's filter (on the processing
  // thread, in turn).
  void PushSolved(SubjectTrack& track, int64_t index);
  Pending& BeginFrame(int64_t frame_number, int64_t capture_time_ns);
  // A subject's filtered frame: its pose goes into that frame's message.
  void AddPose(SubjectTrack& track, const SubjectFrameMeta& meta, const double* channels,
               bool valid, int64_t filter_ns);
  // Several people: a subject missing from a frame after its first (its filter dropped the
  // frame in a long gap) is put in it, holding its last pose, lost.
  void HoldIn(const SubjectTrack& track, Pending* pending) const;
  // Publishes every pending frame no subject still holds; `all`: every pending frame.
  void Release(bool all);
  void EndSubject(int id);
  std::string SubjectName(int id) const;
  // A subject's definition now: the skeleton's, with its fitted bone lengths once it has them.
  pb::SkeletonDef SubjectDef(SubjectTrack& track) const;

  ProcessorSetup setup_;
  PipelineStatsCollector* stats_;
  FrameSource acquire_;
  FrameSink emit_;
  std::string filter_name_;
  int lookahead_ = 0;
  uint64_t sequence_ = 0;
  pb::SkeletonDef skeleton_def_;  // several people: the definition each subject gets first
  BoneFitPlan bone_fit_plan_;     // several people with tracking.fit_bones
  std::unique_ptr<SubjectTrack> single_;  // one person: the subject
  std::map<int, std::unique_ptr<SubjectTrack>> subjects_;  // several people: by subject id
  std::map<int, uint32_t> lost_revisions_;  // several people: a lost subject's last definition
  std::deque<Pending> pending_;
  std::vector<std::unique_ptr<OutputFrame>> spare_;  // frames that went out empty
  int64_t next_index_ = 0;
  SubjectTrack::PoseSink sink_;
  SubjectTrack* sink_track_ = nullptr;

  // Camera path.
  std::unique_ptr<FrameAssembler> assembler_;
  std::unique_ptr<Triangulator> triangulator_;
  std::unique_ptr<PeopleTracker> people_;
  AssemblerStats assembler_seen_;  // counts already added to stats_
  FrameSet sets_[2];  // assembled into in turn: the running solves read one
  KeypointFrame3D points_;
  std::unique_ptr<WorkerPool> workers_;  // several people: the subjects' IK solves
  // Several people: the solves of the last two sets, by frame index; solving_ is the one
  // started last and not yet settled (solves_pending_), or was.
  SolveBatch batches_[2];
  std::vector<pb::SkeletonDef> appeared_defs_;  // AddAppeared's
  SolveBatch* solving_ = nullptr;
  bool solves_pending_ = false;  // started, not yet settled
  int track_keypoints_ = 0;  // layout keypoints
  std::vector<std::vector<int>> joint_keypoints_;  // per joint: keypoints bound in its subtree
  int bound_keypoints_ = 0;
  int64_t received_minus_clock_ns_ = 0;
};

}  // namespace mocap
