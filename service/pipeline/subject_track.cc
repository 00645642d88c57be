#include "service/pipeline/subject_track.h"

#include <algorithm>
#include <cmath>
#include <limits>

#include "ik/input_error.h"
#include "service/clock.h"
#include "service/pipeline/ik_stage.h"
#include "service/pipeline/processor.h"

namespace mocap {

SubjectTrack::SubjectTrack(const ProcessorSetup& setup, std::string name, bool with_ik)
    : name_(std::move(name)),
      filter_(std::make_unique<PoseFilter>(setup.filter, *setup.skeleton, setup.fps)),
      encoder_(*setup.skeleton, setup.unit_m, setup.wire_from_world),
      filtered_(setup.skeleton->num_channels()),
      ring_(filter_->lookahead() + 2) {
  for (SubjectFrameMeta& m : ring_) m.joint_confidence.assign(setup.skeleton->num_joints(), 1.0f);
  for (Solved& s : solved_) {
    s.channels.assign(setup.skeleton->num_channels(), 0.0);
    s.meta.joint_confidence.assign(setup.skeleton->num_joints(), 1.0f);
  }
  if (with_ik) {
    MOCAP_CHECK(setup.keypoint_map != nullptr);
    ik_ = std::make_unique<IkStage>(*setup.skeleton, *setup.keypoint_map, setup.ik,
                                    setup.rest_channels);
  }
}

SubjectTrack::~SubjectTrack() = default;

BoneFitPlan BoneFitPlan::ForFps(double fps) {
  BoneFitPlan plan;
  const auto frames = [&](double s) { return std::max(1, static_cast<int>(std::lround(fps * s))); };
  plan.stride = frames(1.0 / 15);
  plan.delays = {frames(0.5), frames(1.0)};
  return plan;
}

void SubjectTrack::CollectForBoneFit(int64_t index, const BoneFitPlan& plan) {
  MOCAP_CHECK(ik_ != nullptr);
  if (fits_started_ >= plan.fits.size() || index < fit_next_index_) return;
  const size_t n = weights.size();
  const size_t last = static_cast<size_t>(plan.fits.back()) * n;
  if (fit_weights_.size() < last) {
    fit_keypoints_.insert(fit_keypoints_.end(), keypoints_m.begin(), keypoints_m.end());
    fit_weights_.insert(fit_weights_.end(), weights.begin(), weights.end());
    fit_next_index_ = index + plan.stride;
  }
  // The next fit, once the last one is applied.
  if (fit_apply_index_ >= 0 || fit_weights_.size() < static_cast<size_t>(plan.fits[fits_started_]) * n)
    return;
  fit_apply_index_ = index + plan.delays[fits_started_];
  ++fits_started_;
  const IkStage* stage = ik_.get();
  fit_result_ = std::async(std::launch::async, [stage, keypoints = fit_keypoints_, w = fit_weights_] {
    return stage->FitBoneScales(keypoints, w);
  });
}

bool SubjectTrack::ApplyBoneFit(int64_t index) {
  if (fit_apply_index_ < 0 || index < fit_apply_index_) return false;
  fit_apply_index_ = -1;
  BoneFit fit = fit_result_.get();
  if (!fit.ok) return false;
  bone_fit_ = std::move(fit);
  ik_->SetBoneScales(bone_fit_.bone_scale);
  bone_fit_applied_ = true;
  ++skeleton_revision_;
  return true;
}

SubjectFrameMeta& SubjectTrack::NextMeta() {
  MOCAP_CHECK(ring_size_ < ring_.size());
  return ring_[(ring_head_ + ring_size_) % ring_.size()];
}

int64_t SubjectTrack::OldestHeldIndex() const {
  return ring_size_ > 0 ? ring_[ring_head_].index : std::numeric_limits<int64_t>::max();
}

void SubjectTrack::Push(const double* channels, bool reset, const PoseSink& sink) {
  bool valid;
  int64_t index;
  // This frame's metadata, read before the ring takes the frame (NextMeta() is the slot after).
  const pb::TrackingState tracking = NextMeta().tracking;
  const double noise_px = GateNoisePx(NextMeta().reprojection_error_px, NextMeta().views);
  if (reset) {
    // Regained: the frames the filter still holds (the lost stretch) come out before the new
    // segment starts, so that no frame goes missing from the stream. Their metadata sits
    // before this frame's in the ring, which keeps its place.
    const int64_t start = MonotonicNs();
    while (filter_->Flush(filtered_.data(), &valid, &index))
      Emit(filtered_.data(), valid, index, MonotonicNs() - start, sink);
  }
  ++ring_size_;
  const int64_t start = MonotonicNs();
  const bool ready = filter_->Push(channels, tracking != pb::TRACKING_LOST, reset,
                                   filtered_.data(), &valid, &index, noise_px);
  const int64_t filter_ns = MonotonicNs() - start;
  if (ready) Emit(filtered_.data(), valid, index, filter_ns, sink);
  // The filter holds the newest `waiting` frames; older metadata belongs to frames a reset
  // discarded.
  while (ring_size_ > static_cast<size_t>(filter_->waiting())) {
    ring_head_ = (ring_head_ + 1) % ring_.size();
    --ring_size_;
    ++ring_head_index_;
  }
}

void SubjectTrack::Flush(const PoseSink& sink) {
  bool valid;
  int64_t index;
  while (filter_->Flush(filtered_.data(), &valid, &index))
    Emit(filtered_.data(), valid, index, 0, sink);
}

void SubjectTrack::Emit(const double* channels, bool valid, int64_t index, int64_t filter_ns,
                        const PoseSink& sink) {
  // Frames a filter reset discarded never come out: their metadata goes too.
  while (ring_size_ > 0 && ring_head_index_ < index) {
    ring_head_ = (ring_head_ + 1) % ring_.size();
    --ring_size_;
    ++ring_head_index_;
  }
  MOCAP_CHECK(ring_size_ > 0 && ring_head_index_ == index);
  const SubjectFrameMeta& meta = ring_[ring_head_];
  ring_head_ = (ring_head_ + 1) % ring_.size();
  --ring_size_;
  ++ring_head_index_;
  sink(meta, channels, valid, filter_ns);
}

}  // namespace mocap
