#include "service/pipeline/ik_stage.h"

#include "ik/ik_solver.h"

namespace mocap {

struct IkStage::Impl {
  IkSolver solver;
  Impl(const Skeleton& skeleton, const KeypointMap& map, const IkOptions& options)
      : solver(skeleton, map, options) {}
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
  options.Check();
  impl_ = std::make_unique<Impl>(skeleton, map, options);
  if (!rest_channels.empty()) impl_->solver.SetReferenceChannels(rest_channels);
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
  out.status = IkStatusName(r.status);
  return out;
}

void IkStage::Reset() { impl_->solver.Reset(); }

Span<const double> IkStage::joint_confidence() const { return impl_->solver.joint_confidence(); }

}  // namespace mocap
