#include "denoise/dataset.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <filesystem>
#include <mutex>
#include <thread>

#include "ik/fk.h"
#include "ik/input_error.h"
#include "ik/rotation.h"

namespace mocap {

std::string SplitName(Split split) {
  switch (split) {
    case Split::kTrain:
      return "train";
    case Split::kDev:
      return "dev";
    case Split::kTest:
      return "test";
  }
  return "?";
}

std::optional<Split> ParseSplit(std::string_view name) {
  for (Split s : {Split::kTrain, Split::kDev, Split::kTest}) {
    if (SplitName(s) == name) return s;
  }
  return std::nullopt;
}

std::string SplitRuleName(SplitRule rule) { return rule == SplitRule::kStyle ? "style" : "file"; }

std::optional<SplitRule> ParseSplitRule(std::string_view name) {
  for (SplitRule r : {SplitRule::kStyle, SplitRule::kFile}) {
    if (SplitRuleName(r) == name) return r;
  }
  return std::nullopt;
}

std::vector<std::string> SplitScheme::DefaultHeldOutStyles() {
  return {"dataset-1_childish", "dataset-1_proud", "dataset-2_elderly"};
}

std::string SplitScheme::Describe() const {
  if (rule == SplitRule::kFile) return "file";
  std::string out = "style (held out:";
  for (size_t i = 0; i < held_out_styles.size(); ++i)
    out += (i ? ", " : " ") + held_out_styles[i];
  return out + ")";
}

std::string StyleOfFile(const std::string& path) {
  const std::filesystem::path p(path);
  if (p.extension() != ".bvh") return "";
  const std::string stem = p.stem().string();
  // <set>_<motion>_<style>_<take>: at least four fields, the take all digits.
  std::vector<std::string> fields;
  size_t start = 0;
  for (size_t i = 0; i <= stem.size(); ++i) {
    if (i == stem.size() || stem[i] == '_') {
      fields.push_back(stem.substr(start, i - start));
      start = i + 1;
    }
  }
  if (fields.size() < 4) return "";
  const std::string& take = fields.back();
  const std::string& style = fields[fields.size() - 2];
  if (take.empty() || style.empty() || fields.front().empty() ||
      !std::all_of(take.begin(), take.end(), [](char c) { return c >= '0' && c <= '9'; }))
    return "";
  return fields.front() + "_" + style;
}

bool IsHeldOutStyle(const std::string& style, const SplitScheme& scheme) {
  if (style.empty()) return false;
  const std::string bare = style.substr(style.find('_') + 1);
  for (const std::string& held : scheme.held_out_styles) {
    if (held == style || held == bare) return true;
  }
  return false;
}

namespace {

Split SplitByHash(const std::string& path) {
  const std::string name = std::filesystem::path(path).filename().string();
  uint64_t h = 14695981039346656037ull;
  for (unsigned char c : name) {
    h ^= c;
    h *= 1099511628211ull;
  }
  switch (h % 10) {
    case 0:
      return Split::kDev;
    case 1:
      return Split::kTest;
    default:
      return Split::kTrain;
  }
}

}  // namespace

Split SplitOfFile(const std::string& path, const SplitScheme& scheme) {
  const Split by_hash = SplitByHash(path);
  if (scheme.rule == SplitRule::kFile) return by_hash;
  const std::string style = StyleOfFile(path);
  if (style.empty()) return by_hash;
  if (IsHeldOutStyle(style, scheme)) return Split::kDev;
  return by_hash == Split::kTrain ? Split::kTrain : Split::kTest;
}

namespace {

// Every frame's feature angles: frames x layout.num_angles().
std::vector<double> FeatureAngles(const ChannelLayout& layout, const Motion& motion) {
  std::vector<double> angles(static_cast<size_t>(motion.num_frames) * layout.num_angles());
  for (int t = 0; t < motion.num_frames; ++t) {
    layout.AnglesFromFrame(motion.frame(t),
                           angles.data() + static_cast<size_t>(t) * layout.num_angles());
  }
  return angles;
}

Clip MakeClip(const std::string& name, const ChannelLayout& layout, Motion motion) {
  Clip clip;
  clip.name = name;
  clip.angles = FeatureAngles(layout, motion);
  clip.motion = std::move(motion);
  return clip;
}

}  // namespace

std::vector<std::string> SplitFiles(const std::string& dir, std::optional<Split> split,
                                    int max_files, const SplitScheme& scheme) {
  std::error_code ec;
  if (!std::filesystem::is_directory(dir, ec)) throw InputError(dir, "not a directory");
  std::vector<std::string> paths;
  for (const auto& entry : std::filesystem::directory_iterator(dir)) {
    if (entry.is_regular_file() && entry.path().extension() == ".bvh") {
      const std::string path = entry.path().string();
      if (!split || SplitOfFile(path, scheme) == *split) paths.push_back(path);
    }
  }
  std::sort(paths.begin(), paths.end());
  if (paths.empty()) {
    throw InputError(
        dir, "no .bvh files" + (split ? " in the " + SplitName(*split) + " split" : std::string()));
  }
  if (max_files > 0 && max_files < static_cast<int>(paths.size())) {
    std::vector<std::string> spread;
    for (int i = 0; i < max_files; ++i) {
      spread.push_back(paths[static_cast<size_t>(i) * paths.size() / max_files]);
    }
    paths = std::move(spread);
  }
  return paths;
}

MotionSet MotionSet::Load(const std::string& dir, std::optional<Split> split, int max_files,
                          int threads, const LoadProgress& progress, const SplitScheme& scheme) {
  const std::vector<std::string> paths = SplitFiles(dir, split, max_files, scheme);

  std::vector<std::optional<Bvh>> parsed(paths.size());
  std::vector<std::string> errors(paths.size());
  std::atomic<int> next{0}, done{0};
  std::mutex progress_mutex;
  auto worker = [&] {
    for (int i = next++; i < static_cast<int>(paths.size()); i = next++) {
      try {
        parsed[i] = ReadBvhClip(paths[i]);
      } catch (const InputError& e) {
        errors[i] = e.what();
      }
      const int d = ++done;
      if (progress) {
        std::lock_guard<std::mutex> lock(progress_mutex);
        progress(d, static_cast<int>(paths.size()));
      }
    }
  };
  std::vector<std::thread> pool;
  for (int t = 1; t < std::max(1, threads); ++t) pool.emplace_back(worker);
  worker();
  for (std::thread& t : pool) t.join();
  for (size_t i = 0; i < paths.size(); ++i) {
    if (!errors[i].empty()) throw InputError(paths[i], errors[i]);
  }

  MotionSet set;
  set.skeleton_ = parsed[0]->skeleton;
  set.layout_ = ChannelLayout::FromSkeleton(set.skeleton_);
  set.frame_time_s_ = parsed[0]->motion.frame_time_s;
  const std::string signature = set.layout_.Signature();
  for (size_t i = 0; i < paths.size(); ++i) {
    Bvh& bvh = *parsed[i];
    if (bvh.skeleton.num_channels() != set.skeleton_.num_channels() ||
        ChannelLayout::FromSkeleton(bvh.skeleton).Signature() != signature) {
      throw InputError(paths[i],
                       "skeleton differs from " + paths[0] + "'s (joints or channel orders)");
    }
    if (std::fabs(bvh.motion.frame_time_s - set.frame_time_s_) > 1e-6) {
      throw InputError(paths[i], "frame time " + std::to_string(bvh.motion.frame_time_s) +
                                     " s differs from " + paths[0] + "'s " +
                                     std::to_string(set.frame_time_s_) + " s");
    }
    set.clips_.push_back(MakeClip(std::filesystem::path(paths[i]).filename().string(), set.layout_,
                                  std::move(bvh.motion)));
    parsed[i].reset();
  }
  return set;
}

MotionSet MotionSet::FromBvh(const std::vector<std::pair<std::string, Bvh>>& files) {
  MOCAP_CHECK(!files.empty());
  MotionSet set;
  set.skeleton_ = files[0].second.skeleton;
  set.layout_ = ChannelLayout::FromSkeleton(set.skeleton_);
  set.frame_time_s_ = files[0].second.motion.frame_time_s;
  for (const auto& [name, bvh] : files) {
    if (ChannelLayout::FromSkeleton(bvh.skeleton).Signature() != set.layout_.Signature()) {
      throw InputError(name, "skeleton differs from " + files[0].first + "'s");
    }
    if (bvh.motion.num_frames < 1) throw InputError(name, "the clip has no frames");
    set.clips_.push_back(MakeClip(name, set.layout_, bvh.motion));
  }
  return set;
}

int64_t MotionSet::total_frames() const {
  int64_t n = 0;
  for (const Clip& c : clips_) n += c.motion.num_frames;
  return n;
}

int MotionSet::AttachPipelineOutputs(const std::string& dir) {
  std::error_code ec;
  if (!std::filesystem::is_directory(dir, ec)) throw InputError(dir, "not a directory");
  const std::string signature = layout_.Signature();
  int attached = 0;
  for (Clip& clip : clips_) {
    const std::string path = (std::filesystem::path(dir) / clip.name).string();
    if (!std::filesystem::exists(path, ec)) continue;
    const Bvh bvh = ReadBvhClip(path);
    if (ChannelLayout::FromSkeleton(bvh.skeleton).Signature() != signature)
      throw InputError(path, "skeleton differs from the clip " + clip.name + "'s");
    if (bvh.motion.num_frames != clip.motion.num_frames) {
      throw InputError(path, std::to_string(bvh.motion.num_frames) + " frames, the clip " +
                                 clip.name + " has " + std::to_string(clip.motion.num_frames));
    }
    clip.pipeline_angles.push_back(FeatureAngles(layout_, bvh.motion));
    // The top feature joint's place in the clip's parent frame, measured minus true.
    const int top = layout_.joints[0], parent = skeleton_.parent(top);
    std::vector<double> offset(static_cast<size_t>(clip.motion.num_frames) * 3, 0.0);
    WorldPose truth, measured;
    for (int t = 0; t < clip.motion.num_frames; ++t) {
      ForwardKinematics(skeleton_, clip.motion.frame(t), &truth);
      ForwardKinematics(skeleton_, bvh.motion.frame(t), &measured);
      const Eigen::Quaterniond frame =
          parent < 0 ? Eigen::Quaterniond::Identity() : truth.orientation[parent];
      const Eigen::Vector3d d =
          frame.conjugate() * (measured.position[top] - truth.position[top]);
      for (int a = 0; a < 3; ++a) offset[static_cast<size_t>(t) * 3 + a] = d[a];
    }
    clip.pipeline_root_offset.push_back(std::move(offset));
    ++attached;
  }
  return attached;
}

int MotionSet::KeepPaired() {
  clips_.erase(std::remove_if(clips_.begin(), clips_.end(),
                              [](const Clip& c) { return c.pipeline_angles.empty(); }),
               clips_.end());
  return static_cast<int>(clips_.size());
}

std::vector<AngleClip> MotionSet::Donors() const {
  std::vector<AngleClip> donors;
  for (const Clip& c : clips_) donors.push_back({c.angles.data(), c.motion.num_frames});
  return donors;
}

namespace {

// A joint's rotation at frame t of a frames x num_angles array.
Eigen::Quaterniond JointRotation(const ChannelLayout& layout, const double* angles, int64_t t,
                                 int joint) {
  const double* a = angles + t * layout.num_angles() + 3 * joint;
  return QuatFromEuler(Eigen::Vector3d(a[0], a[1], a[2]), layout.orders[joint]);
}

// Frame `pos` (fractional, inside the clip) of the angle array, each joint's rotation slerped
// between the two clip frames around it and written as the Euler triple nearest the angles'
// own interpolation (so the channels stay continuous with the clip's).
void InterpolatedAngles(const ChannelLayout& layout, const double* angles, int64_t frames,
                        double pos, double* out) {
  const int na = layout.num_angles();
  const int64_t i = std::min<int64_t>(static_cast<int64_t>(std::floor(pos)), frames - 1);
  const double f = pos - static_cast<double>(i);
  const double* a = angles + i * na;
  if (f < 1e-9 || i + 1 >= frames) {
    std::copy(a, a + na, out);
    return;
  }
  const double* b = a + na;
  for (int j = 0; j < layout.num_joints(); ++j) {
    const Eigen::Quaterniond q =
        JointRotation(layout, angles, i, j).slerp(f, JointRotation(layout, angles, i + 1, j));
    Eigen::Vector3d near;
    for (int k = 0; k < 3; ++k) near[k] = a[3 * j + k] + f * WrapDeg(b[3 * j + k] - a[3 * j + k]);
    const Eigen::Vector3d e = EulerFromQuatNear(q, layout.orders[j], near);
    for (int k = 0; k < 3; ++k) out[3 * j + k] = e[k];
  }
}

// A twin's error at one clip frame (per joint, the twin's rotation times the clip's inverse)
// applied to another clean frame `onto`: `out` (num_angles), each joint's triple nearest
// `onto`'s moved by the twin's own angle offsets.
void TwinErrorOnto(const ChannelLayout& layout, const double* clip_frame, const double* twin_frame,
                   const double* onto, double* out) {
  for (int j = 0; j < layout.num_joints(); ++j) {
    const Eigen::Quaterniond error =
        JointRotation(layout, twin_frame, 0, j) * JointRotation(layout, clip_frame, 0, j).inverse();
    Eigen::Vector3d near;
    for (int c = 0; c < 3; ++c)
      near[c] = onto[3 * j + c] + WrapDeg(twin_frame[3 * j + c] - clip_frame[3 * j + c]);
    const Eigen::Vector3d e =
        EulerFromQuatNear(error * JointRotation(layout, onto, 0, j), layout.orders[j], near);
    for (int c = 0; c < 3; ++c) out[3 * j + c] = e[c];
  }
}

}  // namespace

WindowSampler::WindowSampler(const MotionSet& set, const WindowConfig& config)
    : set_(set), config_(config), donors_(set.Donors()) {
  MOCAP_CHECK(config.window >= 2);
  int64_t total = 0;
  for (int i = 0; i < static_cast<int>(set.clips().size()); ++i) {
    const int windows = set.clips()[i].motion.num_frames - config.window + 1;
    if (windows <= 0) continue;
    total += windows;
    clip_index_.push_back(i);
    cumulative_.push_back(total);
  }
  if (cumulative_.empty()) {
    throw InputError("data",
                     "no clip has the " + std::to_string(config.window) + " frames a window needs");
  }
}

void WindowSampler::Sample(Rng& rng, double* clean, double* noisy, uint8_t* spike_mask,
                           double* root_offset) const {
  const int na = set_.layout().num_angles();
  const int T = config_.window;
  const int64_t pick =
      static_cast<int64_t>(rng.Uniform() * static_cast<double>(cumulative_.back()));
  const int slot = static_cast<int>(std::upper_bound(cumulative_.begin(), cumulative_.end(), pick) -
                                    cumulative_.begin());
  const int clip_id = clip_index_[slot];
  const int start = static_cast<int>(pick - (slot ? cumulative_[slot - 1] : 0));
  const Clip& clip = set_.clips()[clip_id];
  const ChannelLayout& layout = set_.layout();
  const int64_t clip_frames = clip.motion.num_frames;

  // The speed (speed augmentation): window frame t is clip frame origin + t * speed.
  double speed = 1.0, origin = start;
  if (config_.speed_max > config_.speed_min || config_.speed_min != 1.0) {
    const double lo = std::log(config_.speed_min), hi = std::log(config_.speed_max);
    speed = std::exp(lo + rng.Uniform() * (hi - lo));
    const double span = (T - 1) * speed;
    if (span > static_cast<double>(clip_frames - 1)) {
      speed = 1.0;  // too short a clip for this speed
    } else {
      origin = std::min(origin, static_cast<double>(clip_frames - 1) - span);
    }
  }
  auto position = [&](int t) { return origin + t * speed; };  // clip frame of window frame t
  // At a whole clip frame (every frame at speed 1) InterpolatedAngles copies the clip's.
  for (int t = 0; t < T; ++t)
    InterpolatedAngles(layout, clip.angles.data(), clip_frames, position(t), clean + t * na);
  // (Clips without pipeline outputs draw nothing here: their windows are what they were.)
  if (root_offset) std::fill(root_offset, root_offset + static_cast<size_t>(T) * 3, 0.0);
  if (!clip.pipeline_angles.empty() && rng.Uniform() < config_.pipeline_prob) {
    const int which = rng.UniformInt(static_cast<int>(clip.pipeline_angles.size()));
    const std::vector<double>& measured = clip.pipeline_angles[which];
    const bool has_offset =
        root_offset && which < static_cast<int>(clip.pipeline_root_offset.size());
    // The twin at the nearest clip frame: its own frame there, else its error carried onto the
    // resampled clean frame.
    for (int t = 0; t < T; ++t) {
      const int64_t k = std::min<int64_t>(std::lround(position(t)), clip_frames - 1);
      if (position(t) == static_cast<double>(k)) {
        std::copy_n(measured.begin() + k * na, na, noisy + t * na);
      } else {
        TwinErrorOnto(layout, clip.angles.data() + k * na, measured.data() + k * na, clean + t * na,
                      noisy + t * na);
      }
      if (has_offset)
        std::copy_n(clip.pipeline_root_offset[which].begin() + k * 3, 3, root_offset + t * 3);
    }
    if (spike_mask) std::fill(spike_mask, spike_mask + static_cast<size_t>(T) * na, 0);
  } else {
    // Up to `preroll` window frames before the window, at the same speed.
    const int pre = std::min(static_cast<int>(std::floor(origin / speed + 1e-9)), config_.preroll);
    const int frames = pre + T;
    thread_local std::vector<double> buffer;
    thread_local std::vector<uint8_t> mask;
    buffer.resize(static_cast<size_t>(frames) * na);
    for (int t = 0; t < pre; ++t)
      InterpolatedAngles(layout, clip.angles.data(), clip_frames, position(t - pre),
                         buffer.data() + static_cast<size_t>(t) * na);
    std::copy(clean, clean + static_cast<size_t>(T) * na,
              buffer.begin() + static_cast<size_t>(pre) * na);
    mask.assign(static_cast<size_t>(frames) * na, 0);
    CorruptAngles(set_.layout(), config_.noise, donors_, clip_id, buffer.data(), frames, pre,
                  mask.data(), rng);
    std::copy(buffer.begin() + static_cast<size_t>(pre) * na, buffer.end(), noisy);
    if (spike_mask)
      std::copy(mask.begin() + static_cast<size_t>(pre) * na, mask.end(), spike_mask);
  }

  if (rng.Uniform() < config_.startup_prob) {
    const int k = 1 + rng.UniformInt(T - 1);
    for (int t = 0; t < k; ++t) {
      std::copy(noisy + k * na, noisy + (k + 1) * na, noisy + t * na);
      std::copy(clean + k * na, clean + (k + 1) * na, clean + t * na);
      if (root_offset) std::copy(root_offset + k * 3, root_offset + (k + 1) * 3, root_offset + t * 3);
      if (spike_mask)
        std::copy(spike_mask + k * na, spike_mask + (k + 1) * na, spike_mask + t * na);
    }
  }
  if (rng.Uniform() < config_.gap_prob) {
    const int length = 1 + rng.UniformInt(std::max(1, T / 2));
    const int begin = 1 + rng.UniformInt(T - 1);
    for (int t = begin; t < std::min(T, begin + length); ++t) {
      std::copy(noisy + (t - 1) * na, noisy + t * na, noisy + t * na);
    }
  }
}

}  // namespace mocap
