// One subject's stages behind the processor: its IK (warm-started from its own last pose), its
// temporal filter and the frames that filter holds, and its wire encoder (quaternion signs kept
// continuous). The single-person processor has one; with several people, one per tracked
// subject, made when the subject appears and dropped when it is lost.
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <functional>
#include <future>
#include <memory>
#include <string>
#include <vector>

#include "ik/span.h"
#include "mocap.pb.h"
#include "service/output/skeleton_wire.h"
#include "service/pipeline/ik_stage.h"
#include "service/pipeline/pose_filter.h"

namespace mocap {

struct ProcessorSetup;

// What is known about one of a subject's frames while it waits in the filter.
struct SubjectFrameMeta {
  int64_t index = 0;  // the processor's frame index (every processed set counts one)
  int64_t frame_number = 0;
  int64_t capture_time_ns = 0;
  int64_t last_received_ns = 0;  // monotonic, for latency figures
  int64_t ready_ns = 0;          // monotonic when the solve finished
  int64_t assembly_ns = 0, triangulate_ns = 0, ik_ns = 0;
  uint32_t views = 0;
  float reprojection_error_px = 0, ik_cost = 0;
  pb::TrackingState tracking = pb::TRACKING_OK;
  uint32_t skeleton_revision = 1;  // of the skeleton it was solved on
  std::vector<float> joint_confidence;
};

// When a subject's bone lengths are fitted (several people, tracking.fit_bones): its full
// solves are kept, one every `stride` frames, up to the last of `fits`; when as many are kept
// as a fit asks for, the fit runs on a thread of its own, and is applied its delay later
// (waiting for it if it is not done, so the same input gives the same output). A first fit
// soon, a better one later: a performer's proportions matter from the first second on.
struct BoneFitPlan {
  std::vector<int> fits = {8, 30};   // frames kept, ascending
  std::vector<int> delays = {15, 30};  // per fit
  int stride = 2;
  // Frames kept 15 a second: fits after 0.5 s and 2 s of motion, applied 0.5 s and 1 s later
  // (fits of 8 and 30 frames take about 0.05 s and 0.2 s of a core).
  static BoneFitPlan ForFps(double fps);
};

class SubjectTrack {
 public:
  // A filtered frame: its metadata, channel values, whether the filter had a valid pose, and
  // the filter's compute time.
  using PoseSink = std::function<void(const SubjectFrameMeta& meta, const double* channels,
                                      bool valid, int64_t filter_ns)>;

  // `with_ik`: the camera path (an IK stage from the setup's keypoint map and options).
  // Throws InputError when the filter or the IK cannot be built.
  SubjectTrack(const ProcessorSetup& setup, std::string name, bool with_ik);
  ~SubjectTrack();

  // A frame's solve, kept until the processor pushes it into the filter: its IK output, its
  // metadata, whether the solve restarted the IK (re-acquired) and, when a bone fit was
  // applied before it, the subject's new definition. Two, by the frame's index: the next
  // frame's solve may run while this one is pushed.
  struct Solved {
    std::vector<double> channels;
    SubjectFrameMeta meta;
    bool reset = false;
    bool skeleton_changed = false;
    pb::SkeletonDef definition;  // skeleton_changed
  };

  const std::string& name() const { return name_; }
  IkStage* ik() { return ik_.get(); }
  PoseFilter& filter() { return *filter_; }
  Solved& solved(int64_t index) { return solved_[index & 1]; }
  // The slot the next frame's metadata goes in (fill it, then Push).
  SubjectFrameMeta& NextMeta();
  // Pushes the frame whose metadata NextMeta() holds; ready frames go to `sink`. `reset`: the
  // subject was re-acquired: what the filter holds comes out first, then a new segment starts.
  void Push(const double* channels, bool reset, const PoseSink& sink);
  // Emits every frame still held.
  void Flush(const PoseSink& sink);
  // The processor index of the oldest frame held (INT64_MAX when none is).
  int64_t OldestHeldIndex() const;

  PoseEncoder& encoder() { return encoder_; }
  uint32_t skeleton_revision() const { return skeleton_revision_; }
  // A subject back under its old name: its definitions count on from the last it had.
  void ContinueRevisionsFrom(uint32_t last) { skeleton_revision_ = last + 1; }

  // Bone lengths (needs the IK). After each full solve of frame `index`: keeps its IK input
  // (keypoints_m, weights) as the plan says, and starts a fit when it has enough for one.
  void CollectForBoneFit(int64_t index, const BoneFitPlan& plan);
  // Before solving frame `index`: applies the fit when this is its frame. True when the
  // skeleton changed (skeleton_revision() is one more; the IK solves on ScaledSkeleton()).
  bool ApplyBoneFit(int64_t index);
  const BoneFit* bone_fit() const { return bone_fit_applied_ ? &bone_fit_ : nullptr; }
  // Whether the last solve tracked (so the next ok solve is not "initializing").
  bool tracking = false;
  int64_t solves = 0;  // IK solves so far (a re-acquired subject's filter starts anew)
  int64_t last_frame_number = -1;  // of the last frame emitted
  int64_t first_index = -1;        // processor index of its first frame
  pb::SubjectPose last_pose;       // the last pose emitted (held in frames its filter dropped)
  // The processor's per-solve buffers: the IK's input.
  std::vector<Eigen::Vector3d> keypoints_m;
  std::vector<double> weights;

 private:
  void Emit(const double* channels, bool valid, int64_t index, int64_t filter_ns,
            const PoseSink& sink);

  std::string name_;
  std::unique_ptr<PoseFilter> filter_;
  std::unique_ptr<IkStage> ik_;
  PoseEncoder encoder_;
  std::vector<double> filtered_;
  Solved solved_[2];
  std::vector<SubjectFrameMeta> ring_;  // metadata of frames held by the filter, FIFO
  size_t ring_head_ = 0, ring_size_ = 0;
  int64_t ring_head_index_ = 0;  // filter input index of ring_[ring_head_]
  uint32_t skeleton_revision_ = 1;
  // Bone fit: the frames kept, the running fit (after ik_: it must finish first) and its frame.
  std::vector<Eigen::Vector3d> fit_keypoints_;
  std::vector<double> fit_weights_;
  size_t fits_started_ = 0;
  int64_t fit_next_index_ = -1;
  int64_t fit_apply_index_ = -1;  // of the fit running; -1 when none is
  std::future<BoneFit> fit_result_;
  BoneFit bone_fit_;
  bool bone_fit_applied_ = false;
};

}  // namespace mocap
