// Internal to denoise/ (model.cc and trainer.cc only): the libtorch side of DenoiserModel.
#pragma once

#include <torch/torch.h>

#include <memory>
#include <mutex>

#include "denoise/fast_net.h"
#include "denoise/model.h"

namespace mocap {

// A network: normalised features (B, T, F) -> correction (B, T, F).
class NetBase : public torch::nn::Module {
 public:
  virtual torch::Tensor forward(torch::Tensor x) = 0;
  double flops = 0.0;  // per window
};

struct DenoiserModel::Impl {
  ModelInfo info;
  std::shared_ptr<NetBase> net;
  torch::Tensor mean, stddev;  // (F)
  torch::Tensor relative_std;  // (F), relative input only
  // The libtorch-free engine, built from the weights at the first Run(kAuto).
  std::once_flag fast_once;
  std::unique_ptr<FastNet> fast;

  // Raw features (B, T, F) -> denoised raw features; gradients flow when enabled.
  // Absolute input: the network sees (x - mean) / std and predicts a correction in those units.
  // Relative input: it sees the window relative to its own mean, (x - m_w) / relative_std, and
  // the window mean as context, (m_w - mean) / std, and predicts a correction in relative_std
  // units, so the noise is of order one on every feature whatever the feature's range.
  torch::Tensor Forward(const torch::Tensor& raw) {
    if (!info.relative_input) {
      const torch::Tensor x = (raw - mean) / stddev;
      return (x + net->forward(x)) * stddev + mean;
    }
    const torch::Tensor ref = raw.mean(1, true);
    const torch::Tensor rel = (raw - ref) / relative_std;
    const torch::Tensor context = ((ref - mean) / stddev).expand_as(raw);
    return raw + net->forward(torch::cat({rel, context}, 2)) * relative_std;
  }
};

}  // namespace mocap

namespace mocap {

// The model's part of an archive (parameters, buffers, info); model files and training
// checkpoints share it. ReadModel throws InputError naming `source`.
void WriteModel(const DenoiserModel::Impl& impl, torch::serialize::OutputArchive& archive);
DenoiserModel ReadModel(torch::serialize::InputArchive& archive, const std::string& source);

}  // namespace mocap
