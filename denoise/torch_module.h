// Internal to denoise/: the boundary between the torch-free library (mocap_denoise, linked by
// every program) and the libtorch module (libmocap_torch.so: torch_model.cc, torch_trainer.cc),
// which no program links. The module is loaded with dlopen at the first call that needs
// libtorch (creating, loading, saving a model; training; the training loss), so commands and
// daemon configurations without a network never load libtorch and the ~300 libraries behind
// it. This header is torch-free; both sides are built from the same sources by the same build.
#pragma once

#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "denoise/fast_net.h"
#include "denoise/model.h"
#include "denoise/trainer.h"

namespace mocap {

// One network's weights, held by libtorch (made by the module).
class TorchNet {
 public:
  virtual ~TorchNet() = default;
  virtual int64_t num_parameters() const = 0;
  virtual double flops_per_window() const = 0;
  // DenoiserModel::Run with Engine::kTorch; `info` is the model's.
  virtual void Run(const ModelInfo& info, const float* in, int batch, float* out) const = 0;
  // unet1d only: the network as plain arrays for FastNet (without the normalisation).
  virtual Unet1dSpec ExportUnet1d(const ModelInfo& info) const = 0;
  // Writes the model file (a torch archive); throws InputError naming `path`.
  virtual void Save(const ModelInfo& info, const std::string& path) const = 0;
};

// What the module offers. Every method may be called from any thread.
class TorchModule {
 public:
  virtual ~TorchModule() = default;
  virtual const char* version() const = 0;  // the project version it was built as
  // A new network for `info` (normalisation already filled by NormaliseModelInfo).
  virtual std::unique_ptr<TorchNet> Create(const ModelInfo& info, uint64_t seed) const = 0;
  // Reads a model file; fills *info. Throws InputError naming `path`.
  virtual std::unique_ptr<TorchNet> Load(const std::string& path, ModelInfo* info) const = 0;
  virtual void SetThreads(int threads) const = 0;
  virtual int Threads() const = 0;
  virtual double Loss(const LossConfig& loss, const float* prediction, const float* target,
                      int batch, int frames, int features) const = 0;
  virtual TrainResult Train(const TrainConfig& config, const MotionSet& train, const MotionSet& dev,
                            const TrainCallbacks& callbacks) const = 0;
};

// The module's one exported symbol: extern "C" const TorchModule* mocap_torch_module(int abi),
// nullptr when `abi` is not the module's kTorchModuleAbi. Bump it when this header changes.
inline constexpr int kTorchModuleAbi = 1;
inline constexpr const char* kTorchModuleEntry = "mocap_torch_module";
using TorchModuleEntry = const TorchModule* (*)(int abi);

// The module, loaded at the first call (thread-safe; never unloaded). Throws InputError naming
// the paths tried when it cannot be found or loaded.
const TorchModule& Torch();
// Whether Torch() has loaded the module in this process.
bool TorchModuleLoaded();

// Where to look, in order: `env_override` alone when set and non-empty (MOCAPD_TORCH_MODULE);
// else next to the executable, the install layout relative to the executable
// (bin/../lib/mocapd/), the build tree's module, the configured install path.
std::vector<std::string> TorchModuleCandidates(const char* env_override,
                                               const std::string& executable_dir);
// dlopens the first candidate that exists and returns its TorchModule. Throws InputError: none
// exists (naming every path tried), dlopen fails, or the file is not this build's module.
const TorchModule* LoadTorchModule(const std::vector<std::string>& candidates);
// Called by the module on its own copy of this library: its calls reach it without dlopen.
void ProvideTorchModule(const TorchModule* module);

// Torch-free parts of the model format, shared by both sides.
std::string ModelInfoToJson(const ModelInfo& info);
// Throws InputError(source, ...) on a record that is not a usable mocapd model info.
ModelInfo ModelInfoFromJson(const std::string& text, const std::string& source);
// Fills empty normalisation (zero mean, unit std) and clamps the stds away from zero.
void NormaliseModelInfo(ModelInfo* info);

struct DenoiserModel::Impl {
  ModelInfo info;
  std::unique_ptr<TorchNet> torch;
  // The libtorch-free engine, built from the weights at the first Run(kAuto).
  std::once_flag fast_once;
  std::unique_ptr<FastNet> fast;
};

}  // namespace mocap
