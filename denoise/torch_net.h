// Internal to the libtorch module (torch_model.cc and torch_trainer.cc only): the libtorch side
// of DenoiserModel. Nothing outside the module includes this header.
#pragma once

#include <torch/torch.h>

#include <memory>
#include <string>

#include "denoise/model.h"
#include "denoise/torch_module.h"
#include "denoise/trainer.h"

namespace mocap {

// A network: normalised features (B, T, F) -> correction (B, T, F).
class NetBase : public torch::nn::Module {
 public:
  virtual torch::Tensor forward(torch::Tensor x) = 0;
  double flops = 0.0;  // per window
};

// A model's network and normalisation in libtorch (the TorchNet of DenoiserModel::Impl).
class TorchDenoiser final : public TorchNet {
 public:
  std::shared_ptr<NetBase> net;
  torch::Tensor mean, stddev;  // (F)
  torch::Tensor relative_std;  // (F), relative input only
  bool relative_input = false;
  float max_correction = 0.0f;  // ModelInfo::max_correction
  bool pose_context = true;     // ModelInfo::pose_context
  torch::Tensor base;           // BaseSmoother (T, T); undefined: the identity

  // Raw features (B, T, F) -> denoised raw features; gradients flow when enabled.
  // Absolute input: the network sees (x - mean) / std and predicts a correction in those units.
  // Relative input: it sees the window relative to its own mean, (x - m_w) / relative_std, and
  // the window mean as context, (m_w - mean) / std, and predicts a correction in relative_std
  // units, so the noise is of order one on every feature whatever the feature's range.
  // With max_correction c > 0 the correction n (raw units) is applied as c * tanh(n / c).
  torch::Tensor Forward(const torch::Tensor& raw) const {
    torch::Tensor correction;
    if (!relative_input) {
      correction = net->forward((raw - mean) / stddev) * stddev;
    } else {
      const torch::Tensor ref = raw.mean(1, true);
      const torch::Tensor rel = (raw - ref) / relative_std;
      if (pose_context) {
        const torch::Tensor context = ((ref - mean) / stddev).expand_as(raw);
        correction = net->forward(torch::cat({rel, context}, 2)) * relative_std;
      } else {
        correction = net->forward(rel) * relative_std;
      }
    }
    if (max_correction > 0.0f) correction = max_correction * torch::tanh(correction / max_correction);
    return (base.defined() ? torch::matmul(base.to(raw.dtype()), raw) : raw) + correction;
  }

  int64_t num_parameters() const override;
  double flops_per_window() const override;
  void Run(const ModelInfo& info, const float* in, int batch, float* out) const override;
  Unet1dSpec ExportUnet1d(const ModelInfo& info) const override;
  void Save(const ModelInfo& info, const std::string& path) const override;
};

// The module's network of a valid model (every network is made by this module).
TorchDenoiser& TorchNetOf(const DenoiserModel& model);

// The model's part of an archive (parameters, buffers, info); model files and training
// checkpoints share it. ReadModel throws InputError naming `source`.
void WriteModel(const DenoiserModel& model, torch::serialize::OutputArchive& archive);
DenoiserModel ReadModel(torch::serialize::InputArchive& archive, const std::string& source);

// torch_trainer.cc: what DenoiseLoss and Train run.
double TorchLoss(const LossConfig& loss, const float* prediction, const float* target, int batch,
                 int frames, int features);
TrainResult TorchTrain(const TrainConfig& config, const MotionSet& train, const MotionSet& dev,
                       const TrainCallbacks& callbacks);

}  // namespace mocap
