// The libtorch side of DenoiserModel (part of libmocap_torch.so): the networks, the model
// file, and the module's entry point (see torch_module.h).
#include <algorithm>
#include <cstring>
#include <filesystem>

#include "denoise/fast_net.h"
#include "denoise/torch_net.h"
#include "ik/input_error.h"

namespace mocap {
namespace {

namespace nn = torch::nn;

// ---- unet1d -------------------------------------------------------------------------------
// Pre-activation residual block over time: x + conv(relu(conv(relu(x)))), second conv
// zero-initialised so a new network starts as the identity.
class ResBlock1dImpl : public nn::Module {
 public:
  ResBlock1dImpl(int width, int length, double* flops)
      : conv1_(register_module("conv1", nn::Conv1d(nn::Conv1dOptions(width, width, 3).padding(1)))),
        conv2_(
            register_module("conv2", nn::Conv1d(nn::Conv1dOptions(width, width, 3).padding(1)))) {
    torch::NoGradGuard no_grad;
    conv2_->weight.zero_();
    conv2_->bias.zero_();
    *flops += 2 * 2.0 * width * width * 3 * length;
  }
  torch::Tensor forward(torch::Tensor x) { return x + conv2_(torch::relu(conv1_(torch::relu(x)))); }
  const nn::Conv1d& conv1() const { return conv1_; }
  const nn::Conv1d& conv2() const { return conv2_; }

 private:
  nn::Conv1d conv1_, conv2_;
};
TORCH_MODULE(ResBlock1d);

std::vector<float> ToVector(const torch::Tensor& t) {
  const torch::Tensor c = t.detach().to(torch::kFloat32).contiguous();
  return std::vector<float>(c.data_ptr<float>(), c.data_ptr<float>() + c.numel());
}

template <typename ConvModule>
ConvSpec Spec(const ConvModule& conv, bool transpose) {
  ConvSpec s;
  const auto& w = conv->weight;
  s.transpose = transpose;
  s.in = static_cast<int>(transpose ? w.size(0) : w.size(1));
  s.out = static_cast<int>(transpose ? w.size(1) : w.size(0));
  s.kernel = static_cast<int>(w.size(2));
  s.stride = static_cast<int>(conv->options.stride()->at(0));
  s.weight = ToVector(w);
  s.bias = ToVector(conv->bias);
  return s;
}

int Halve(int length) { return (length + 1) / 2; }

class Unet1d : public NetBase {
 public:
  Unet1d(const NetConfig& config, int in_features, int features, int window) {
    const std::vector<int>& w = config.widths;
    const int levels = static_cast<int>(w.size());
    std::vector<int> length(levels);
    length[0] = window;
    for (int l = 1; l < levels; ++l) length[l] = Halve(length[l - 1]);
    stem_ = register_module("stem", nn::Conv1d(nn::Conv1dOptions(in_features, w[0], 3).padding(1)));
    flops += 2.0 * in_features * w[0] * 3 * window;
    for (int l = 0; l < levels; ++l) {
      nn::Sequential enc, dec;
      for (int b = 0; b < config.blocks[l]; ++b)
        enc->push_back(ResBlock1d(w[l], length[l], &flops));
      encoders_.push_back(register_module("enc" + std::to_string(l), enc));
      if (l + 1 < levels) {
        downs_.push_back(
            register_module("down" + std::to_string(l),
                            nn::Conv1d(nn::Conv1dOptions(w[l], w[l + 1], 3).stride(2).padding(1))));
        flops += 2.0 * w[l] * w[l + 1] * 3 * length[l + 1];
        ups_.push_back(register_module(
            "up" + std::to_string(l),
            nn::ConvTranspose1d(nn::ConvTranspose1dOptions(w[l + 1], w[l], 2).stride(2))));
        flops += 2.0 * w[l + 1] * w[l] * 2 * length[l + 1];
        for (int b = 0; b < config.blocks[l]; ++b)
          dec->push_back(ResBlock1d(w[l], length[l], &flops));
        decoders_.push_back(register_module("dec" + std::to_string(l), dec));
      }
    }
    head_ = register_module("head", nn::Conv1d(nn::Conv1dOptions(w[0], features, 1)));
    flops += 2.0 * w[0] * features * window;
    torch::NoGradGuard no_grad;
    head_->weight.mul_(0.1);
    head_->bias.zero_();
  }

  Unet1dSpec Export(const NetConfig& config, int features, int window) const {
    Unet1dSpec spec;
    spec.features = features;
    spec.window = window;
    spec.widths = config.widths;
    spec.blocks = config.blocks;
    spec.stem = Spec(stem_, false);
    spec.head = Spec(head_, false);
    auto level = [](const nn::Sequential& seq) {
      std::vector<ConvSpec> convs;
      for (const auto& m : *seq) {
        const auto& block = m.get<ResBlock1dImpl>();
        convs.push_back(Spec(block.conv1(), false));
        convs.push_back(Spec(block.conv2(), false));
      }
      return convs;
    };
    for (const auto& e : encoders_) spec.encoder.push_back(level(e));
    for (const auto& d : decoders_) spec.decoder.push_back(level(d));
    for (const auto& d : downs_) spec.down.push_back(Spec(d, false));
    for (const auto& u : ups_) spec.up.push_back(Spec(u, true));
    return spec;
  }

  torch::Tensor forward(torch::Tensor x) override {
    torch::Tensor h = stem_(x.transpose(1, 2));
    const int levels = static_cast<int>(encoders_.size());
    std::vector<torch::Tensor> skips;
    for (int l = 0; l < levels; ++l) {
      if (!encoders_[l]->is_empty()) h = encoders_[l]->forward(h);
      if (l + 1 < levels) {
        skips.push_back(h);
        h = downs_[l](torch::relu(h));
      }
    }
    for (int l = levels - 2; l >= 0; --l) {
      h = ups_[l](torch::relu(h));
      const int64_t length = skips[l].size(2);
      if (h.size(2) != length) h = h.narrow(2, 0, length);
      h = h + skips[l];
      if (!decoders_[l]->is_empty()) h = decoders_[l]->forward(h);
    }
    return head_(torch::relu(h)).transpose(1, 2);
  }

 private:
  nn::Conv1d stem_{nullptr}, head_{nullptr};
  std::vector<nn::Sequential> encoders_, decoders_;
  std::vector<nn::Conv1d> downs_;
  std::vector<nn::ConvTranspose1d> ups_;
};

// ---- resnet50 -----------------------------------------------------------------------------
// The paper's network as we read it: the window is an image of T (time) x J (joints) with the
// per-joint features as channels; ResNet50 bottleneck stages (1x1, 3x3, 1x1 x4) stride over
// time only, and a mirrored decoder upsamples time and adds the encoder's skip connections.
class BottleneckImpl : public nn::Module {
 public:
  BottleneckImpl(int in, int mid, int stride, int out_length, int joints, double* flops)
      : conv1_(register_module("conv1", nn::Conv2d(nn::Conv2dOptions(in, mid, 1).bias(false)))),
        bn1_(register_module("bn1", nn::BatchNorm2d(mid))),
        conv2_(register_module(
            "conv2",
            nn::Conv2d(nn::Conv2dOptions(mid, mid, 3).stride({stride, 1}).padding(1).bias(false)))),
        bn2_(register_module("bn2", nn::BatchNorm2d(mid))),
        conv3_(
            register_module("conv3", nn::Conv2d(nn::Conv2dOptions(mid, 4 * mid, 1).bias(false)))),
        bn3_(register_module("bn3", nn::BatchNorm2d(4 * mid))) {
    const double out_positions = static_cast<double>(out_length) * joints;
    *flops += 2.0 * out_positions * (in * mid * stride + mid * mid * 9 + mid * 4 * mid);
    if (in != 4 * mid || stride != 1) {
      shortcut_ = register_module(
          "shortcut",
          nn::Sequential(
              nn::Conv2d(nn::Conv2dOptions(in, 4 * mid, 1).stride({stride, 1}).bias(false)),
              nn::BatchNorm2d(4 * mid)));
      *flops += 2.0 * out_positions * in * 4 * mid;
    }
    torch::NoGradGuard no_grad;
    bn3_->weight.zero_();  // starts as the identity (plus shortcut)
  }
  torch::Tensor forward(torch::Tensor x) {
    torch::Tensor y = torch::relu(bn1_(conv1_(x)));
    y = torch::relu(bn2_(conv2_(y)));
    y = bn3_(conv3_(y));
    return torch::relu(y + (shortcut_.is_empty() ? x : shortcut_->forward(x)));
  }

 private:
  nn::Conv2d conv1_;
  nn::BatchNorm2d bn1_;
  nn::Conv2d conv2_;
  nn::BatchNorm2d bn2_;
  nn::Conv2d conv3_;
  nn::BatchNorm2d bn3_;
  nn::Sequential shortcut_{nullptr};
};
TORCH_MODULE(Bottleneck);

class Resnet50 : public NetBase {
 public:
  // inputs: 1 (features) or 2 (relative features, then context features: see torch_net.h).
  Resnet50(const NetConfig& config, int features, int joints, int window, int inputs)
      : joints_(joints), per_joint_(features / joints), inputs_(inputs) {
    const int base = config.widths[0];
    const int stages = static_cast<int>(config.blocks.size());
    stem_ = register_module(
        "stem",
        nn::Sequential(
            nn::Conv2d(nn::Conv2dOptions(inputs_ * per_joint_, base, 3).padding(1).bias(false)),
            nn::BatchNorm2d(base), nn::Functional(torch::relu)));
    flops += 2.0 * window * joints * inputs_ * per_joint_ * base * 9;
    int in = base, length = window;
    std::vector<int> out_width, out_length;
    for (int s = 0; s < stages; ++s) {
      const int mid = base << s;
      const int stride = s == 0 ? 1 : 2;
      if (stride == 2) length = Halve(length);
      nn::Sequential stage;
      for (int b = 0; b < config.blocks[s]; ++b) {
        stage->push_back(Bottleneck(in, mid, b == 0 ? stride : 1, length, joints, &flops));
        in = 4 * mid;
      }
      encoders_.push_back(register_module("enc" + std::to_string(s), stage));
      out_width.push_back(in);
      out_length.push_back(length);
    }
    for (int s = stages - 1; s >= 1; --s) {
      const int to = out_width[s - 1];
      ups_.push_back(register_module(
          "up" + std::to_string(s),
          nn::Sequential(
              nn::ConvTranspose2d(
                  nn::ConvTranspose2dOptions(out_width[s], to, {2, 1}).stride({2, 1}).bias(false)),
              nn::BatchNorm2d(to))));
      flops += 2.0 * out_length[s] * 2 * joints * out_width[s] * to;
      nn::Sequential stage;
      for (int b = 0; b < config.blocks[s - 1]; ++b) {
        stage->push_back(Bottleneck(to, to / 4, 1, out_length[s - 1], joints, &flops));
      }
      decoders_.push_back(register_module("dec" + std::to_string(s), stage));
    }
    head_ = register_module("head", nn::Conv2d(nn::Conv2dOptions(out_width[0], per_joint_, 1)));
    flops += 2.0 * window * joints * out_width[0] * per_joint_;
    torch::NoGradGuard no_grad;
    head_->weight.mul_(0.1);
    head_->bias.zero_();
  }

  torch::Tensor forward(torch::Tensor x) override {
    const int64_t B = x.size(0), T = x.size(1), F = static_cast<int64_t>(joints_) * per_joint_;
    // Per joint, its features (and with two inputs, its context features) become the channels.
    torch::Tensor image = x.narrow(2, 0, F).reshape({B, T, joints_, per_joint_});
    if (inputs_ == 2)
      image = torch::cat({image, x.narrow(2, F, F).reshape({B, T, joints_, per_joint_})}, 3);
    torch::Tensor h = stem_->forward(image.permute({0, 3, 1, 2}));
    std::vector<torch::Tensor> skips;
    for (auto& stage : encoders_) {
      h = stage->forward(h);
      skips.push_back(h);
    }
    const int stages = static_cast<int>(encoders_.size());
    for (int i = 0; i < stages - 1; ++i) {
      const int s = stages - 1 - i;
      h = ups_[i]->forward(h);
      const int64_t length = skips[s - 1].size(2);
      if (h.size(2) != length) h = h.narrow(2, 0, length);
      h = decoders_[i]->forward(torch::relu(h + skips[s - 1]));
    }
    return head_(h).permute({0, 2, 3, 1}).reshape({B, T, joints_ * per_joint_});
  }

 private:
  int joints_, per_joint_, inputs_;
  nn::Sequential stem_{nullptr};
  std::vector<nn::Sequential> encoders_, ups_, decoders_;
  nn::Conv2d head_{nullptr};
};

std::shared_ptr<NetBase> BuildNet(const ModelInfo& info) {
  info.net.Check();
  const int inputs = info.relative_input && info.pose_context ? 2 : 1;
  if (info.net.arch == Arch::kUnet1d) {
    return std::make_shared<Unet1d>(info.net, inputs * info.num_features(), info.num_features(),
                                    info.window);
  }
  return std::make_shared<Resnet50>(info.net, info.num_features(), info.num_joints, info.window,
                                    inputs);
}

constexpr const char* kInfoKey = "mocap_model_info";

// A new network for `info` (normalisation filled), parameters from `seed`.
std::unique_ptr<TorchDenoiser> NewNet(const ModelInfo& info, uint64_t seed) {
  torch::manual_seed(seed);
  auto net = std::make_unique<TorchDenoiser>();
  net->net = BuildNet(info);
  net->mean = torch::tensor(info.feature_mean);
  net->stddev = torch::tensor(info.feature_std);
  net->relative_input = info.relative_input;
  if (info.relative_input) net->relative_std = torch::tensor(info.relative_std);
  net->max_correction = info.max_correction;
  net->pose_context = info.pose_context;
  if (info.base_sigma_frames > 0.0f) {
    net->base = torch::tensor(BaseSmoother(info.window, info.base_sigma_frames))
                    .reshape({info.window, info.window});
  }
  net->net->eval();
  return net;
}

void WriteArchive(const ModelInfo& info, const NetBase& net,
                  torch::serialize::OutputArchive& archive) {
  archive.write(kInfoKey, c10::IValue(ModelInfoToJson(info)));
  for (const auto& p : net.named_parameters())
    archive.write("param." + p.key(), p.value().detach());
  for (const auto& b : net.named_buffers()) archive.write("buffer." + b.key(), b.value(), true);
}

// The model of an archive: its info into *info, its network returned.
std::unique_ptr<TorchDenoiser> ReadArchive(torch::serialize::InputArchive& archive,
                                           const std::string& source, ModelInfo* info) {
  c10::IValue value;
  if (!archive.try_read(kInfoKey, value) || !value.isString()) {
    throw InputError(source,
                     "torch archive without mocapd model info (not a mocapd denoiser model)");
  }
  *info = ModelInfoFromJson(value.toStringRef(), source);
  if (info->window < 2) throw InputError(source, "window must be at least 2 frames");
  if (info->num_joints <= 0) throw InputError(source, "no feature joints");
  info->net.Check();
  NormaliseModelInfo(info);
  std::unique_ptr<TorchDenoiser> net = NewNet(*info, 0);
  torch::NoGradGuard no_grad;
  for (auto& p : net->net->named_parameters()) {
    torch::Tensor t;
    if (!archive.try_read("param." + p.key(), t))
      throw InputError(source, "model lacks parameter " + p.key());
    if (!t.sizes().equals(p.value().sizes()))
      throw InputError(source, "parameter " + p.key() + " has the wrong shape");
    p.value().copy_(t);
  }
  for (auto& b : net->net->named_buffers()) {
    torch::Tensor t;
    if (!archive.try_read("buffer." + b.key(), t, true))
      throw InputError(source, "model lacks buffer " + b.key());
    b.value().copy_(t);
  }
  net->net->eval();
  return net;
}

// The module's TorchModule: the one object the executable reaches through mocap_torch_module.
class LibTorchModule final : public TorchModule {
 public:
  const char* version() const override { return MOCAP_TORCH_MODULE_VERSION; }
  std::unique_ptr<TorchNet> Create(const ModelInfo& info, uint64_t seed) const override {
    return NewNet(info, seed);
  }
  std::unique_ptr<TorchNet> Load(const std::string& path, ModelInfo* info) const override {
    torch::serialize::InputArchive archive;
    try {
      archive.load_from(path);
    } catch (const c10::Error& e) {
      throw InputError(path, "not a torch archive (damaged or not a model)");
    }
    return ReadArchive(archive, path, info);
  }
  void SetThreads(int threads) const override { torch::set_num_threads(std::max(1, threads)); }
  int Threads() const override { return torch::get_num_threads(); }
  double Loss(const LossConfig& loss, const float* prediction, const float* target, int batch,
              int frames, int features) const override {
    return TorchLoss(loss, prediction, target, batch, frames, features);
  }
  TrainResult Train(const TrainConfig& config, const MotionSet& train, const MotionSet& dev,
                    const TrainCallbacks& callbacks) const override {
    return TorchTrain(config, train, dev, callbacks);
  }
};

}  // namespace

int64_t TorchDenoiser::num_parameters() const {
  int64_t n = 0;
  for (const auto& p : net->parameters()) n += p.numel();
  return n;
}

double TorchDenoiser::flops_per_window() const { return net->flops; }

void TorchDenoiser::Run(const ModelInfo& info, const float* in, int batch, float* out) const {
  c10::InferenceMode guard;
  const int64_t T = info.window, F = info.num_features();
  const torch::Tensor x = torch::from_blob(const_cast<float*>(in), {batch, T, F}, torch::kFloat32);
  const torch::Tensor y = Forward(x).contiguous();
  std::memcpy(out, y.data_ptr<float>(), sizeof(float) * batch * T * F);
}

Unet1dSpec TorchDenoiser::ExportUnet1d(const ModelInfo& info) const {
  MOCAP_CHECK(info.net.arch == Arch::kUnet1d);
  return static_cast<const Unet1d&>(*net).Export(info.net, info.num_features(), info.window);
}

void TorchDenoiser::Save(const ModelInfo& info, const std::string& path) const {
  torch::serialize::OutputArchive archive;
  WriteArchive(info, *net, archive);
  const std::string tmp = path + ".tmp";
  try {
    archive.save_to(tmp);
  } catch (const c10::Error& e) {
    throw InputError(path, "cannot write the model file");
  }
  std::error_code ec;
  std::filesystem::rename(tmp, path, ec);
  if (ec) throw InputError(path, "cannot write the model file: " + ec.message());
}

TorchDenoiser& TorchNetOf(const DenoiserModel& model) {
  MOCAP_CHECK(model.valid() && model.impl()->torch);
  return static_cast<TorchDenoiser&>(*model.impl()->torch);
}

void WriteModel(const DenoiserModel& model, torch::serialize::OutputArchive& archive) {
  WriteArchive(model.info(), *TorchNetOf(model).net, archive);
}

DenoiserModel ReadModel(torch::serialize::InputArchive& archive, const std::string& source) {
  ModelInfo info;
  std::unique_ptr<TorchDenoiser> net = ReadArchive(archive, source, &info);
  // A model of this info, then the archive's network in place of its fresh one.
  DenoiserModel model = DenoiserModel::Create(info, 0);
  model.impl()->torch = std::move(net);
  return model;
}

}  // namespace mocap

// The entry point the torch-free side finds with dlsym (torch_module.h).
extern "C" __attribute__((visibility("default"))) const mocap::TorchModule* mocap_torch_module(
    int abi) {
  if (abi != mocap::kTorchModuleAbi) return nullptr;
  static const mocap::LibTorchModule module;
  // This module carries its own copy of mocap_denoise: its DenoiserModel calls (the trainer's)
  // reach this object directly.
  mocap::ProvideTorchModule(&module);
  return &module;
}
