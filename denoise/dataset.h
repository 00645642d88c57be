// Motion files for training and evaluation: a deterministic split by file, loading a folder of
// BVH files that share one skeleton, and drawing noisy/clean training windows.
#pragma once

#include <cstdint>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "denoise/channel_layout.h"
#include "denoise/noise.h"
#include "denoise/random.h"
#include "ik/bvh.h"

namespace mocap {

// Which files train a model and which measure it. Every file is in exactly one split.
//
// A file's style is read from its name, `<set>_<motion>_<style>_<take>.bvh` (the Bandai Namco
// datasets' naming: "dataset-2_walk_elderly_004.bvh" has the style "dataset-2_elderly").
//
// SplitRule::kStyle, the default, holds whole styles out: every file of a held-out style is
// `dev`, so dev measures motion the model never saw in kind (another way of moving, in the
// Bandai Namco data other performers too). Of the other styles, the files that the file hash
// puts in dev or test are `test`: other takes of styles the model trained on, a secondary
// figure that measures memory more than denoising. The rest is `train`. A file whose name
// does not follow the naming falls back to the file hash.
//
// SplitRule::kFile: the file hash alone, FNV-1a (64 bit) of the base name modulo 10: 0 -> dev,
// 1 -> test, everything else -> train. Stable across machines and independent of the folder.
enum class Split { kTrain, kDev, kTest };
std::string SplitName(Split split);
std::optional<Split> ParseSplit(std::string_view name);

enum class SplitRule { kStyle, kFile };
std::string SplitRuleName(SplitRule rule);
std::optional<SplitRule> ParseSplitRule(std::string_view name);

struct SplitScheme {
  SplitRule rule = SplitRule::kStyle;
  // "<set>_<style>" ("dataset-1_proud") or a bare style ("proud": that style in every set).
  std::vector<std::string> held_out_styles = DefaultHeldOutStyles();

  // dataset-1 childish and proud, dataset-2 elderly: 336 of the 2,192 files.
  static std::vector<std::string> DefaultHeldOutStyles();
  // "style (held out: a, b, c)" or "file".
  std::string Describe() const;
};

// "<set>_<style>" of a file named <set>_<motion>_<style>_<take>.bvh, "" for any other name.
std::string StyleOfFile(const std::string& path);
bool IsHeldOutStyle(const std::string& style, const SplitScheme& scheme);
Split SplitOfFile(const std::string& path, const SplitScheme& scheme = {});

// The *.bvh files of `dir` (in name order) that belong to `split` (all when empty); with
// max_files > 0, that many spread evenly over the name order. Throws InputError when `dir` is
// not a folder or holds no such file.
std::vector<std::string> SplitFiles(const std::string& dir, std::optional<Split> split,
                                    int max_files = 0, const SplitScheme& scheme = {});

struct Clip {
  std::string name;            // base name of the file
  Motion motion;               // every channel
  std::vector<double> angles;  // frames x layout.num_angles(), the feature angles
  // The same motion as a capture pipeline measured it (AttachPipelineOutputs), one entry per
  // folder that has it: frames x num_angles each.
  std::vector<std::vector<double>> pipeline_angles;
  // Per pipeline output: frames x 3, where it puts the top feature joint (the body's root), in
  // the clip's own frame of that joint's parent (file units), minus where the clip has it. The
  // IK's angles are fitted together with its root, so an angle error can compensate a root
  // error; the position loss needs both (LossConfig::position_weight).
  std::vector<std::vector<double>> pipeline_root_offset;
};

// Called with (files done, files total).
using LoadProgress = std::function<void(int, int)>;

class MotionSet {
 public:
  // Reads the *.bvh files of `dir` (in name order) that belong to `split` (all when empty);
  // with max_files > 0, that many spread evenly over the name order. Every file must have
  // the first one's skeleton layout and frame time (InputError naming the file otherwise).
  // Uses up to `threads` threads.
  static MotionSet Load(const std::string& dir, std::optional<Split> split, int max_files = 0,
                        int threads = 2, const LoadProgress& progress = nullptr,
                        const SplitScheme& scheme = {});
  // From clips already in memory (tests): all must share `skeleton`.
  static MotionSet FromBvh(const std::vector<std::pair<std::string, Bvh>>& files);

  const Skeleton& skeleton() const { return skeleton_; }
  const ChannelLayout& layout() const { return layout_; }
  const std::vector<Clip>& clips() const { return clips_; }
  double frame_time_s() const { return frame_time_s_; }
  int64_t total_frames() const;
  // Views of every clip's angles, for spike donors.
  std::vector<AngleClip> Donors() const;
  // Pairs each clip with dir/<its file name> where that exists: the clip as the camera
  // pipeline measured it (`mocap eval-pipeline --write-ik`), the same skeleton and frame
  // count. Returns how many clips got one; InputError naming the file on a mismatch.
  int AttachPipelineOutputs(const std::string& dir);
  // Drops the clips without a pipeline output; returns how many remain.
  int KeepPaired();

 private:
  Skeleton skeleton_;
  ChannelLayout layout_;
  std::vector<Clip> clips_;
  double frame_time_s_ = 1.0 / 30.0;
};

// How training windows are made.
struct WindowConfig {
  int window = 16;
  NoiseConfig noise;
  // Frames before the window that are corrupted too, so spikes that started earlier reach
  // into it as they do in a stream.
  int preroll = 48;
  // Probability that a window imitates a stream's start (first k frames replaced by copies of
  // frame k, k ~ U{1..window-1}) and that it contains a gap (a run of 1..window/2 noisy
  // frames held at the previous noisy frame, targets unchanged).
  double startup_prob = 0.1;
  double gap_prob = 0.1;
  // A window of a clip with pipeline outputs takes its noisy input from one of them (picked
  // uniformly) with this probability, instead of synthetic noise.
  double pipeline_prob = 0.5;
  // Speed augmentation: each window plays its clip at a speed drawn log-uniformly from
  // [speed_min, speed_max] (1.25: frames 1.25 clip frames apart), so the network sees faster and
  // slower performers than the training files hold. Joint rotations are slerped between clip
  // frames; a twin's error (its rotation times the clip's inverse, and its root offset) is taken
  // from the nearest clip frame, so the chain's noise keeps its size and does not get smoothed by
  // the interpolation; synthetic noise is made on the resampled window. A clip too short for a
  // window at that speed plays at 1. 1, 1: off (no random draw either).
  double speed_min = 1.0, speed_max = 1.0;
};

// Draws windows uniformly over all positions of all clips of at least `window` frames.
class WindowSampler {
 public:
  WindowSampler(const MotionSet& set, const WindowConfig& config);
  int num_windows() const { return static_cast<int>(cumulative_.empty() ? 0 : cumulative_.back()); }
  // clean, noisy: window x num_angles; spike_mask may be null. root_offset (window x 3, may be
  // null): the noisy input's root minus the clean one's (Clip::pipeline_root_offset; 0 for
  // synthetic noise, which leaves the root alone).
  void Sample(Rng& rng, double* clean, double* noisy, uint8_t* spike_mask,
              double* root_offset = nullptr) const;

 private:
  const MotionSet& set_;
  WindowConfig config_;
  std::vector<AngleClip> donors_;
  std::vector<int> clip_index_;
  std::vector<int64_t> cumulative_;
};

}  // namespace mocap
