// The torch-free side of training: argument checks and validation; the training itself and the
// loss run in the libtorch module (torch_trainer.cc), loaded on first use.
#include "denoise/trainer.h"

#include <algorithm>

#include "denoise/torch_module.h"
#include "ik/input_error.h"
#include "ik/rotation.h"

namespace mocap {

double DenoiseLoss(const LossConfig& loss, const float* prediction, const float* target, int batch,
                   int frames, int features) {
  return Torch().Loss(loss, prediction, target, batch, frames, features);
}

TrainResult Train(const TrainConfig& config, const MotionSet& train, const MotionSet& dev,
                  const TrainCallbacks& callbacks) {
  config.Check();  // before loading libtorch: a bad argument needs no module
  TrainConfig c = config;
  if (c.weight_by_reach)
    c.loss.feature_weights = ReachWeights(train.skeleton(), train.layout(), c.representation);
  c.loss.position_weight = c.position_weight;
  if (c.position_weight > 0.0) c.loss.fk = KinematicsOf(train.skeleton(), train.layout());
  if (!c.loss_lookaheads.empty())
    c.loss.frame_weights = StreamFrameWeights(c.windows.window, c.loss_lookaheads);
  return Torch().Train(c, train, dev, callbacks);
}

void TrainConfig::Check() const {
  net.Check();
  windows.noise.Check();
  if (windows.window < 4) throw InputError("train", "window must be at least 4 frames");
  if (epochs < 1) throw InputError("train", "epochs must be >= 1");
  if (samples_per_epoch < 1) throw InputError("train", "samples-per-epoch must be >= 1");
  if (batch < 1) throw InputError("train", "batch must be >= 1");
  if (!(lr > 0.0)) throw InputError("train", "lr must be > 0");
  if (val_windows < 1) throw InputError("train", "val-windows must be >= 1");
  if (loss.alpha < 0 || loss.beta < 0 || !(loss.dt_s > 0))
    throw InputError("train", "alpha, beta must be >= 0");
  if (!(max_correction_deg >= 0.0 && max_correction_deg <= 180.0))
    throw InputError("train", "max-correction-deg must be in [0, 180]");
  if (!(base_sigma_frames >= 0.0f)) throw InputError("train", "base-sigma must be >= 0");
  if (!(position_weight >= 0.0)) throw InputError("train", "position-weight must be >= 0");
  if (!(windows.speed_min > 0.0 && windows.speed_min <= windows.speed_max &&
        windows.speed_max <= 4.0))
    throw InputError("train", "speed-augment must be MIN,MAX with 0 < MIN <= MAX <= 4");
  if (position_weight > 0.0 && representation != Representation::kRot6d)
    throw InputError("train", "the position term needs --representation rot6d");
  for (const int l : loss_lookaheads) {
    if (l < 0 || l >= windows.window)
      throw InputError("train",
                       "loss-lookaheads must be in [0, window - 1], got " + std::to_string(l));
  }
  if (resume && checkpoint.empty()) throw InputError("train", "--resume needs a checkpoint path");
}

std::vector<float> StreamFrameWeights(int window, const std::vector<int>& lookaheads,
                                      double floor) {
  std::vector<double> use(static_cast<size_t>(window), 0.0);
  for (const int lookahead : lookaheads) {
    const double total = (lookahead + 1.0) * (lookahead + 2.0) / 2.0;  // sum of 1 + k, k <= L
    for (int k = 0; k <= lookahead && k < window; ++k) use[window - 1 - k] += (1.0 + k) / total;
  }
  double mean = 0.0;
  for (const double u : use) mean += u / window;
  if (!(mean > 0.0)) return std::vector<float>(static_cast<size_t>(window), 1.0f);
  for (double& u : use) u = std::max(u, floor * mean);
  mean = 0.0;
  for (const double u : use) mean += u / window;
  std::vector<float> weights(use.size());
  for (size_t t = 0; t < use.size(); ++t) weights[t] = static_cast<float>(use[t] / mean);
  return weights;
}

std::vector<float> ReachWeights(const Skeleton& skeleton, const ChannelLayout& layout,
                                Representation representation) {
  const int n = skeleton.num_joints();
  std::vector<Eigen::Vector3d> rest(n, Eigen::Vector3d::Zero());
  for (int j = 0; j < n; ++j) {  // parents come first
    const int p = skeleton.parent(j);
    rest[j] = (p < 0 ? Eigen::Vector3d::Zero() : rest[p]) + skeleton.offset(j);
  }
  const int joints = layout.num_joints();
  std::vector<double> reach(joints, 0.0);
  for (int f = 0; f < joints; ++f) {
    const int j = layout.joints[f];
    for (int k = 0; k < n; ++k)
      if (k != j && skeleton.IsAncestorOrSelf(j, k)) reach[f] += (rest[k] - rest[j]).squaredNorm();
  }
  double mean = 0.0;
  for (double r : reach) mean += r / joints;
  if (!(mean > 0.0)) mean = 1.0;
  for (double& r : reach) r = std::max(r / mean, 0.05);
  double renormalise = 0.0;
  for (double r : reach) renormalise += r / joints;
  const int per_joint = FeatureWidth(representation, 1);
  std::vector<float> weights;
  for (double r : reach) weights.insert(weights.end(), per_joint, static_cast<float>(r / renormalise));
  return weights;
}

LossConfig::Kinematics KinematicsOf(const Skeleton& skeleton, const ChannelLayout& layout) {
  const int n = skeleton.num_joints();
  std::vector<Eigen::Vector3d> rest(n, Eigen::Vector3d::Zero());
  for (int j = 0; j < n; ++j) {
    const int p = skeleton.parent(j);
    rest[j] = (p < 0 ? Eigen::Vector3d::Zero() : rest[p]) + skeleton.offset(j);
  }
  // The feature joint each joint hangs from: itself, or its nearest feature ancestor.
  std::vector<int> feature_of(n, -1);
  for (int f = 0; f < layout.num_joints(); ++f) feature_of[layout.joints[f]] = f;
  std::vector<int> carrier(n, -1);
  for (int j = 0; j < n; ++j) {
    const int p = skeleton.parent(j);
    carrier[j] = feature_of[j] >= 0 ? feature_of[j] : (p < 0 ? -1 : carrier[p]);
  }
  const Eigen::Vector3d origin = rest[layout.joints[0]];
  double spread = 0.0;
  int counted = 0;
  for (int j = 0; j < n; ++j) {
    if (carrier[j] < 0) continue;
    spread += (rest[j] - origin).squaredNorm();
    ++counted;
  }
  const double scale = counted > 0 && spread > 0 ? std::sqrt(spread / counted) : 1.0;
  LossConfig::Kinematics k;
  k.scale = scale;
  auto push = [&](std::vector<float>* v, const Eigen::Vector3d& d) {
    for (int a = 0; a < 3; ++a) v->push_back(static_cast<float>(d[a] / scale));
  };
  for (int f = 0; f < layout.num_joints(); ++f) {
    const int j = layout.joints[f];
    const int p = skeleton.parent(j);
    const int parent = p < 0 ? -1 : carrier[p];
    k.parent.push_back(parent);
    push(&k.offset, parent < 0 ? Eigen::Vector3d(Eigen::Vector3d::Zero())
                                : Eigen::Vector3d(rest[j] - rest[layout.joints[parent]]));
  }
  for (int j = 0; j < n; ++j) {
    if (feature_of[j] >= 0 || carrier[j] < 0) continue;
    const int c = carrier[j];
    // A point that moves with its carrier (an end site, an unrotated joint below it).
    k.leaf_parent.push_back(c);
    push(&k.leaf_offset, rest[j] - rest[layout.joints[c]]);
  }
  return k;
}

double WindowAngleMse(const DenoiserModel& model, const ChannelLayout& layout, const double* noisy,
                      const double* clean, int count) {
  const ModelInfo& info = model.info();
  const int T = info.window, na = layout.num_angles(), F = info.num_features();
  constexpr int kChunk = 256;
  std::vector<float> in, out;
  std::vector<double> angles(na);
  double sum = 0.0;
  for (int first = 0; first < count; first += kChunk) {
    const int n = std::min(kChunk, count - first);
    in.resize(static_cast<size_t>(n) * T * F);
    out.resize(in.size());
    for (int i = 0; i < n; ++i) {
      EncodeWindow(info.representation, layout, noisy + static_cast<size_t>(first + i) * T * na, T,
                   in.data() + static_cast<size_t>(i) * T * F);
    }
    model.Run(in.data(), n, out.data(), DenoiserModel::Engine::kTorch);
    for (int i = 0; i < n; ++i) {
      for (int t = 0; t < T; ++t) {
        const size_t row = (static_cast<size_t>(first + i) * T + t) * na;
        DecodeFrame(info.representation, layout, out.data() + (static_cast<size_t>(i) * T + t) * F,
                    noisy + row, angles.data());
        for (int a = 0; a < na; ++a) {
          const double d = WrapDeg(angles[a] - clean[row + a]);
          sum += d * d;
        }
      }
    }
  }
  return sum / (static_cast<double>(count) * T * na);
}

}  // namespace mocap
