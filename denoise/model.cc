// The torch-free side of DenoiserModel: the model's record, validation, and FastNet for
// streaming. Everything that needs libtorch goes through Torch() (torch_module.h), so the
// module is loaded only when a network is created, loaded, saved or run on libtorch.
#include "denoise/model.h"

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <nlohmann/json.hpp>

#include "denoise/fast_net.h"
#include "denoise/torch_module.h"
#include "ik/input_error.h"

namespace mocap {
namespace {

using nlohmann::json;

constexpr int kFormatVersion = 1;

ModelInfo InfoFromJson(const json& j, const std::string& path) {
  if (j.value("format", "") != "mocapd-denoiser")
    throw InputError(path, "not a mocapd denoiser model");
  if (j.value("version", 0) != kFormatVersion) {
    throw InputError(path, "model format version " + std::to_string(j.value("version", 0)) +
                               ", expected " + std::to_string(kFormatVersion));
  }
  ModelInfo info;
  const auto arch = ParseArch(j.at("arch").get<std::string>());
  const auto rep = ParseRepresentation(j.at("representation").get<std::string>());
  if (!arch) throw InputError(path, "unknown arch " + j.at("arch").dump());
  if (!rep) throw InputError(path, "unknown representation " + j.at("representation").dump());
  info.net.arch = *arch;
  info.net.widths = j.at("widths").get<std::vector<int>>();
  info.net.blocks = j.at("blocks").get<std::vector<int>>();
  info.representation = *rep;
  info.window = j.at("window").get<int>();
  info.fps = j.at("fps").get<double>();
  info.layout_signature = j.at("layout_signature").get<std::string>();
  info.num_joints = j.at("num_joints").get<int>();
  info.feature_mean = j.at("feature_mean").get<std::vector<float>>();
  info.feature_std = j.at("feature_std").get<std::vector<float>>();
  info.training_json = j.value("training", json::object()).dump();
  const std::string input = j.value("input", "absolute");
  if (input != "absolute" && input != "relative")
    throw InputError(path, "unknown input '" + input + "'");
  info.relative_input = input == "relative";
  if (info.relative_input) {
    info.relative_std = j.at("relative_std").get<std::vector<float>>();
    if (static_cast<int>(info.relative_std.size()) != info.num_features()) {
      throw InputError(path, "relative normalisation has the wrong number of features");
    }
  }
  info.pose_context = j.value("pose_context", true);
  info.max_correction = j.value("max_correction", 0.0f);
  info.base_sigma_frames = j.value("base_sigma_frames", 0.0f);
  if (!(info.base_sigma_frames >= 0.0f)) throw InputError(path, "base_sigma_frames is negative");
  if (!(info.max_correction >= 0.0f)) throw InputError(path, "max_correction is negative");
  if (static_cast<int>(info.feature_mean.size()) != info.num_features() ||
      static_cast<int>(info.feature_std.size()) != info.num_features()) {
    throw InputError(path, "normalisation has the wrong number of features");
  }
  return info;
}

}  // namespace

std::string ModelInfoToJson(const ModelInfo& info) {
  json j;
  j["format"] = "mocapd-denoiser";
  j["version"] = kFormatVersion;
  j["arch"] = ArchName(info.net.arch);
  j["widths"] = info.net.widths;
  j["blocks"] = info.net.blocks;
  j["representation"] = RepresentationName(info.representation);
  j["window"] = info.window;
  j["fps"] = info.fps;
  j["layout_signature"] = info.layout_signature;
  j["num_joints"] = info.num_joints;
  j["feature_mean"] = info.feature_mean;
  j["feature_std"] = info.feature_std;
  j["input"] = info.relative_input ? "relative" : "absolute";
  if (info.relative_input) j["relative_std"] = info.relative_std;
  if (info.relative_input && !info.pose_context) j["pose_context"] = false;
  if (info.max_correction > 0.0f) j["max_correction"] = info.max_correction;
  if (info.base_sigma_frames > 0.0f) j["base_sigma_frames"] = info.base_sigma_frames;
  j["training"] = json::parse(info.training_json);
  return j.dump();
}

ModelInfo ModelInfoFromJson(const std::string& text, const std::string& source) {
  try {
    return InfoFromJson(json::parse(text), source);
  } catch (const json::exception& e) {
    throw InputError(source, std::string("bad model info: ") + e.what());
  }
}

void NormaliseModelInfo(ModelInfo* info) {
  const int F = info->num_features();
  if (info->feature_mean.empty()) info->feature_mean.assign(F, 0.0f);
  if (info->feature_std.empty()) info->feature_std.assign(F, 1.0f);
  MOCAP_CHECK(static_cast<int>(info->feature_mean.size()) == F &&
              static_cast<int>(info->feature_std.size()) == F);
  for (float& s : info->feature_std) s = std::max(s, 1e-6f);
  if (info->relative_input) {
    if (info->relative_std.empty()) info->relative_std.assign(F, 1.0f);
    MOCAP_CHECK(static_cast<int>(info->relative_std.size()) == F);
    for (float& v : info->relative_std) v = std::max(v, 1e-6f);
  }
}

std::vector<float> BaseSmoother(int window, float sigma_frames) {
  std::vector<float> m(static_cast<size_t>(window) * window, 0.0f);
  for (int t = 0; t < window; ++t) {
    if (!(sigma_frames > 0.0f)) {
      m[static_cast<size_t>(t) * window + t] = 1.0f;
      continue;
    }
    std::vector<double> weight(window);
    double sum = 0.0;
    for (int s = 0; s < window; ++s) {
      weight[s] = std::exp(-0.5 * (t - s) * (t - s) / (sigma_frames * sigma_frames));
      sum += weight[s];
    }
    for (int s = 0; s < window; ++s)
      m[static_cast<size_t>(t) * window + s] = static_cast<float>(weight[s] / sum);
  }
  return m;
}

std::string ArchName(Arch arch) { return arch == Arch::kUnet1d ? "unet1d" : "resnet50"; }

std::optional<Arch> ParseArch(std::string_view name) {
  if (name == "unet1d") return Arch::kUnet1d;
  if (name == "resnet50") return Arch::kResnet50;
  return std::nullopt;
}

NetConfig NetConfig::Default(Arch arch) {
  NetConfig c;
  c.arch = arch;
  if (arch == Arch::kUnet1d) {
    c.widths = {96, 128, 160};
    c.blocks = {1, 1, 2};
  } else {
    c.widths = {64};
    c.blocks = {3, 4, 6, 3};
  }
  return c;
}

void NetConfig::Check() const {
  auto positive = [](const std::vector<int>& v) {
    for (int x : v) {
      if (x <= 0) return false;
    }
    return !v.empty();
  };
  if (!positive(widths)) throw InputError("model", "widths must be positive numbers");
  if (arch == Arch::kUnet1d) {
    if (blocks.size() != widths.size())
      throw InputError("model", "unet1d needs one block count per width");
    for (int b : blocks) {
      if (b < 0) throw InputError("model", "block counts must be >= 0");
    }
  } else {
    if (widths.size() != 1) throw InputError("model", "resnet50 takes one width (the base width)");
    if (!positive(blocks)) throw InputError("model", "resnet50 block counts must be positive");
  }
}

DenoiserModel::DenoiserModel() = default;
DenoiserModel::~DenoiserModel() = default;
DenoiserModel::DenoiserModel(DenoiserModel&&) noexcept = default;
DenoiserModel& DenoiserModel::operator=(DenoiserModel&&) noexcept = default;

DenoiserModel DenoiserModel::Create(const ModelInfo& info, uint64_t seed) {
  if (info.window < 2) throw InputError("model", "window must be at least 2 frames");
  if (info.num_joints <= 0) throw InputError("model", "no feature joints");
  info.net.Check();
  DenoiserModel model;
  model.impl_ = std::make_unique<Impl>();
  model.impl_->info = info;
  NormaliseModelInfo(&model.impl_->info);
  model.impl_->torch = Torch().Create(model.impl_->info, seed);
  return model;
}

DenoiserModel DenoiserModel::Load(const std::string& path) {
  std::error_code ec;
  if (!std::filesystem::is_regular_file(path, ec)) throw InputError(path, "no such model file");
  DenoiserModel model;
  model.impl_ = std::make_unique<Impl>();
  model.impl_->torch = Torch().Load(path, &model.impl_->info);
  return model;
}

void DenoiserModel::Save(const std::string& path) const {
  MOCAP_CHECK(impl_);
  impl_->torch->Save(impl_->info, path);
}

const ModelInfo& DenoiserModel::info() const {
  MOCAP_CHECK(impl_);
  return impl_->info;
}

void DenoiserModel::set_training_json(const std::string& text) {
  MOCAP_CHECK(impl_);
  if (!json::accept(text)) throw CheckError("training record is not JSON");
  impl_->info.training_json = text;
}

int64_t DenoiserModel::num_parameters() const {
  MOCAP_CHECK(impl_);
  return impl_->torch->num_parameters();
}

double DenoiserModel::flops_per_window() const {
  MOCAP_CHECK(impl_);
  return impl_->torch->flops_per_window();
}

void DenoiserModel::CheckLayout(const ChannelLayout& layout, const std::string& source) const {
  MOCAP_CHECK(impl_);
  const std::string signature = layout.Signature();
  if (signature != impl_->info.layout_signature) {
    throw InputError(source,
                     "skeleton does not match the model: the model was trained on joints [" +
                         impl_->info.layout_signature + "], this skeleton has [" + signature + "]");
  }
}

void DenoiserModel::Run(const float* in, int batch, float* out, Engine engine) const {
  MOCAP_CHECK(impl_);
  if (batch <= 0) return;
  if (engine == Engine::kAuto && impl_->info.net.arch == Arch::kUnet1d) {
    std::call_once(impl_->fast_once, [this] {
      Unet1dSpec spec = impl_->torch->ExportUnet1d(impl_->info);
      spec.mean = impl_->info.feature_mean;
      spec.stddev = impl_->info.feature_std;
      spec.relative = impl_->info.relative_input;
      spec.relative_std = impl_->info.relative_std;
      spec.max_correction = impl_->info.max_correction;
      spec.pose_context = impl_->info.pose_context;
      if (impl_->info.base_sigma_frames > 0.0f)
        spec.base = BaseSmoother(impl_->info.window, impl_->info.base_sigma_frames);
      impl_->fast = std::make_unique<FastNet>(spec);
    });
    impl_->fast->Run(in, batch, out);
    return;
  }
  impl_->torch->Run(impl_->info, in, batch, out);
}

}  // namespace mocap
