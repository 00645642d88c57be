// The denoising network (libtorch behind a pimpl: this header is torch-free).
//
// A model maps a window of T frames of features (see channel_layout.h) to denoised features
// of the same shape. Inside: per-channel normalisation, a network that predicts the
// correction to its normalised input, and the inverse normalisation. A model file is one
// torch archive holding the parameters and a JSON record (ModelInfo) with everything needed
// to use it: architecture, window, representation, frame rate, normalisation, the skeleton's
// feature layout, and how it was trained.
#pragma once

#include <cstdint>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "denoise/channel_layout.h"

namespace mocap {

enum class Arch {
  kUnet1d,    // compact real-time default: temporal conv encoder-decoder, residual blocks
  kResnet50,  // the paper's: ResNet50 bottleneck stages over (time, joint), time-only strides
};
std::string ArchName(Arch arch);
std::optional<Arch> ParseArch(std::string_view name);

struct NetConfig {
  Arch arch = Arch::kUnet1d;
  // unet1d: channels per time resolution (T, T/2, ...); resnet50: one value, the base width.
  std::vector<int> widths;
  // unet1d: residual blocks per resolution (encoder and decoder alike); resnet50: bottleneck
  // blocks per stage (the decoder mirrors them).
  std::vector<int> blocks;

  // The defaults of each architecture.
  static NetConfig Default(Arch arch);
  // Throws InputError("model", ...) on an unusable configuration.
  void Check() const;
};

struct ModelInfo {
  NetConfig net;
  Representation representation = Representation::kEulerUnwrapped;
  int window = 16;
  double fps = 30.0;
  std::string layout_signature;     // ChannelLayout::Signature() of the training skeleton
  int num_joints = 0;               // feature joints
  std::vector<float> feature_mean;  // per feature
  std::vector<float> feature_std;   // per feature
  // Relative input (see torch_net.h): the window relative to its mean, plus the mean as context.
  bool relative_input = false;
  std::vector<float> relative_std;  // per feature: spread of a window around its mean
  // Relative input: whether the window's mean (the absolute pose) goes in as context. Without
  // it the network sees only how the pose moves within the window, so it cannot learn the
  // postures of the training performers and pull another performer's towards them.
  bool pose_context = true;
  // Bounded correction: the output is input + c * tanh(n / c) for the network's correction n
  // (raw feature units, per element), so no input moves by more than c, and a small correction
  // passes as it is. 0: unbounded (n itself, the paper's residual).
  float max_correction = 0.0f;
  // The estimate the correction is added to: the input itself (0), or the input smoothed along
  // time within the window by a Gaussian of this many frames (truncated at the window's ends and
  // renormalised), so the network starts from a classical filter's answer and learns what that
  // misses. Same in both engines (BaseSmoother).
  float base_sigma_frames = 0.0f;
  std::string training_json =
      "{}";  // how it was made: command, data, seed, epochs, metrics, license

  int num_features() const { return FeatureWidth(representation, num_joints); }
};

// ModelInfo::base_sigma_frames as a window x window matrix (row-major): base[t] = sum over s
// of m[t][s] * input[s]. The identity when sigma is 0.
std::vector<float> BaseSmoother(int window, float sigma_frames);

// Sets libtorch's intra-op thread count (Debian's build starts with one). Per-frame streaming
// wants 1; training wants every core.
void SetTorchThreads(int threads);
int TorchThreads();

class DenoiserModel {
 public:
  DenoiserModel();
  ~DenoiserModel();
  DenoiserModel(DenoiserModel&&) noexcept;
  DenoiserModel& operator=(DenoiserModel&&) noexcept;
  DenoiserModel(const DenoiserModel&) = delete;
  DenoiserModel& operator=(const DenoiserModel&) = delete;

  // A freshly initialised network (parameters from `seed`); info.feature_mean/std must be set
  // (or empty: zero mean, unit std).
  static DenoiserModel Create(const ModelInfo& info, uint64_t seed);
  // Throws InputError naming the path when the file is missing, not a model, or damaged.
  static DenoiserModel Load(const std::string& path);
  // Throws InputError naming the path when it cannot be written.
  void Save(const std::string& path) const;

  bool valid() const { return impl_ != nullptr; }
  const ModelInfo& info() const;
  void set_training_json(const std::string& json);
  int64_t num_parameters() const;
  // Floating-point operations of one forward pass over one window (2 per multiply-add).
  double flops_per_window() const;

  // Throws InputError(source, ...) unless `layout` is the layout the model was trained on.
  void CheckLayout(const ChannelLayout& layout, const std::string& source) const;

  enum class Engine {
    kAuto,   // unet1d: the libtorch-free FastNet (fast_net.h), built from the weights at first use;
             // other networks: libtorch
    kTorch,  // always libtorch, with the current weights (training and validation use this)
  };
  // Inference: in and out are batch x window x num_features (raw features, not normalised).
  // kAuto runs on the calling thread only; kTorch also uses libtorch's intra-op threads.
  // Safe to call from several threads at once.
  void Run(const float* in, int batch, float* out, Engine engine = Engine::kAuto) const;

  struct Impl;
  Impl* impl() const { return impl_.get(); }

 private:
  std::unique_ptr<Impl> impl_;
};

}  // namespace mocap
