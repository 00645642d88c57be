#include "service/pipeline/ik_stage.h"

#include "ik/ik_solver.h"

#include <algorithm>

namespace mocap {

struct IkStage::Impl {
  const Skeleton& skeleton;
  const KeypointMap& map;
  IkOptions options;
  std::vector<double> rest_channels;
  IkSolver solver;
  Impl(const Skeleton& skeleton, const KeypointMap& map, const IkOptions& options,
       Span<const double> rest)
      : skeleton(skeleton), map(map), options(options), rest_channels(rest.begin(), rest.end()),
        solver(skeleton, map, options) {
    if (!rest_channels.empty()) solver.SetReferenceChannels(rest_channels);
  }
};

IkStage::IkStage(const Skeleton& skeleton, const KeypointMap& map, const IkConfig& config,
                 Span<const double> rest_channels) {
  IkOptions options;
  options.loss = config.robust_loss == "cauchy" ? IkOptions::Loss::kCauchy
                 : config.robust_loss == "none" ? IkOptions::Loss::kSquared
                                                : IkOptions::Loss::kHuber;
  options.robust_scale_m = config.loss_scale_m;
  options.prior_weight = config.prior_weight;
  options.twist_prior_weight = config.twist_prior_weight;
  options.max_iterations = config.max_iterations;
  options.min_keypoints = config.min_keypoints;
  options.max_rms_error_m = config.max_rms_error_m;
  options.outlier_m = config.outlier_m;
  options.Check();
  impl_ = std::make_unique<Impl>(skeleton, map, options, rest_channels);
}

IkStage::~IkStage() = default;

IkStageResult IkStage::Solve(Span<const Eigen::Vector3d> keypoints_m, Span<const double> weights,
                             Span<double> channels_out) {
  const IkResult r = impl_->solver.Solve(keypoints_m, weights, channels_out);
  IkStageResult out;
  out.ok = IkSolved(r.status);
  out.partial = r.status == IkStatus::kPartial;
  out.initialised = r.initialised;
  out.cost = r.cost;
  out.rms_error_m = r.rms_error_m;
  out.keypoints_used = r.keypoints_used;
  out.outliers = r.outliers;
  out.status = IkStatusName(r.status);
  return out;
}

void IkStage::Reset() { impl_->solver.Reset(); }

Span<const double> IkStage::joint_confidence() const { return impl_->solver.joint_confidence(); }

BoneFit IkStage::FitBoneScales(Span<const Eigen::Vector3d> keypoints_m,
                               Span<const double> weights) const {
  IkSolver solver(impl_->skeleton, impl_->map, impl_->options);
  if (!impl_->rest_channels.empty()) solver.SetReferenceChannels(impl_->rest_channels);
  BoneScaleOptions options;
  options.max_frames = static_cast<int>(keypoints_m.size() / std::max(1, impl_->map.layout->size()));
  const BoneScaleResult r = solver.CalibrateBoneScales(keypoints_m, weights, options);
  BoneFit fit;
  fit.ok = r.status == IkStatus::kOk;
  fit.frames_used = r.frames_used;
  fit.rms_error_m = r.rms_error_m;
  fit.bone_scale = r.bone_scale;
  return fit;
}

void IkStage::SetBoneScales(Span<const double> bone_scale) { impl_->solver.SetBoneScales(bone_scale); }

Skeleton IkStage::ScaledSkeleton() const { return impl_->solver.ScaledSkeleton(); }

}  // namespace mocap
