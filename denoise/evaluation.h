// Evaluation of denoisers over whole files in streaming mode (`mocap eval-denoise`) and the
// grid search that tunes the classical baselines (`mocap tune-filters`).
#pragma once

#include <cstdint>
#include <functional>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "denoise/dataset.h"
#include "denoise/filters.h"
#include "denoise/metrics.h"
#include "denoise/model.h"
#include "denoise/noise.h"
#include "denoise/streaming_denoiser.h"

namespace mocap {

// A clip after the noise process: every channel (root channels clean), and which angles
// spikes replaced (frames x num_angles).
struct CorruptedClip {
  std::vector<double> channels;
  std::vector<uint8_t> spike_mask;
  NoiseRecord record;
};

// Corrupts every clip of `set` with its own generator Rng(seed, FNV-1a(file name)), so a
// file gets the same noise whatever else is evaluated with it; spike donors are the set's
// other clips.
std::vector<CorruptedClip> CorruptClips(const MotionSet& set, const NoiseConfig& noise,
                                        uint64_t seed);

// Every clip of `set` as the camera pipeline measured it: its first pipeline output's angles
// (MotionSet::AttachPipelineOutputs) over the clip's channels, no spike mask. Every clip must
// have one (MotionSet::KeepPaired).
std::vector<CorruptedClip> PipelineClips(const MotionSet& set);

// Tuned parameters of the classical filters, per filter and lookahead.
class TunedFilters {
 public:
  // Untuned fallbacks.
  static TunedFilters Defaults();
  // The JSON `mocap tune-filters` writes; throws InputError naming the file.
  static TunedFilters Load(const std::string& path);
  void Save(const std::string& path, const std::string& extra_json = "{}") const;

  void Set(FilterKind kind, int lookahead, const FilterParams& params, double angle_rmse_deg = -1);
  // The parameters for `lookahead`, or those of the nearest tuned lookahead below it (above
  // when none is below); the untuned default when the filter was never tuned.
  FilterParams Get(FilterKind kind, int lookahead) const;
  // Get for a stream at `stream_fps` whose lookahead is `lookahead` of its frames: the entry
  // for the same lookahead in time, with the parameters counted in frames (Savitzky–Golay and
  // Gaussian `past`, `sigma_frames`) scaled to the stream's, so that a filter tuned at 30 fps
  // spans the same time at 120. Those in Hz stay.
  FilterParams GetAt(FilterKind kind, int lookahead, double stream_fps) const;
  // Frames of the stream at `stream_fps` in frames of the tuned rate, rounded.
  int TunedFrames(int frames, double stream_fps) const;
  bool Has(FilterKind kind) const;
  // Offline forward-backward Butterworth (order, cutoff).
  FilterParams zero_phase;
  // The rate the parameters were tuned at (the data's; a file without "fps" was tuned at 30):
  // their lookaheads and their parameters in frames are frames of it.
  double fps = 30.0;

 private:
  struct Entry {
    FilterParams params;
    double angle_rmse_deg = -1;
  };
  std::map<FilterKind, std::map<int, Entry>> entries_;
};

struct EvalConfig {
  NoiseConfig noise;
  uint64_t seed = 1;
  std::vector<int> lookaheads = {0, 2, 4, 8};
  std::vector<FilterKind> filters = {FilterKind::kOneEuro, FilterKind::kButterworth,
                                     FilterKind::kSavgol, FilterKind::kGaussian};
  TunedFilters tuned = TunedFilters::Defaults();
  bool zero_phase = false;    // add the offline forward-backward Butterworth row
  double units_to_mm = 10.0;  // the data's unit (cm)
  int threads = 2;
  int lanes = 64;  // files streamed side by side (one network call per frame for all)
  int max_gap_frames = 8;
  bool ensemble = true;  // StreamingConfig::ensemble for the model
};

struct EvalRow {
  std::string
      method;  // noisy, one_euro, butterworth, savgol, gaussian, model, butterworth_zero_phase
  int lookahead = 0;  // -1: offline (whole file)
  DenoiseMetrics metrics;
};

struct EvalReport {
  int files = 0;
  int64_t frames = 0;
  NoiseConfig noise;
  uint64_t seed = 0;
  std::vector<EvalRow> rows;
  std::string model_path;
  // {"data": {...}, "noise": {...}, "results": [...]} as `mocap eval-denoise --json` writes it.
  std::string ToJson() const;
};

using EvalProgress = std::function<void(const std::string& what, double done, double total)>;

// Streams every corrupted clip through a StreamingDenoiser built from `config` (+ model) and
// returns the metrics; `outputs` (when non-null) receives each clip's denoised channels.
DenoiseMetrics RunStreaming(const MotionSet& set, const std::vector<CorruptedClip>& clips,
                            const StreamingConfig& config,
                            std::shared_ptr<const DenoiserModel> model, double units_to_mm,
                            int threads, bool angles_only = false,
                            std::vector<std::vector<double>>* outputs = nullptr,
                            const std::function<void(int)>& clip_done = nullptr);

// noisy, every filter at every lookahead, and the model (when given) at every lookahead.
EvalReport EvaluateDenoise(const MotionSet& set, const EvalConfig& config,
                           std::shared_ptr<const DenoiserModel> model,
                           const EvalProgress& progress = nullptr);

struct TuneConfig {
  NoiseConfig noise;
  uint64_t seed = 1;
  std::vector<int> lookaheads = {0, 2, 4, 8};
  std::vector<FilterKind> filters = {FilterKind::kOneEuro, FilterKind::kButterworth,
                                     FilterKind::kSavgol, FilterKind::kGaussian};
  bool zero_phase = true;
  int threads = 2;
  // Score candidates by joint position error (FK, clean root) instead of angle RMSE: on the
  // camera chain's output the angles the keypoints do not constrain (bone twists) dominate the
  // RMSE, and no filter changes them.
  bool by_mpjpe = false;
};

struct TuneRow {
  FilterKind kind;
  int lookahead;  // -1: zero phase
  FilterParams params;
  double angle_rmse_deg;
  int candidates;
  double mpjpe_mm = -1;  // with by_mpjpe: the score
};

// Grid search by angle RMSE; returns the best per filter and lookahead in `rows`.
TunedFilters TuneFilters(const MotionSet& set, const TuneConfig& config, std::vector<TuneRow>* rows,
                         const EvalProgress& progress = nullptr);
// The same on inputs given (aligned with set.clips(): e.g. PipelineClips); config.noise unused.
TunedFilters TuneFilters(const MotionSet& set, const std::vector<CorruptedClip>& clips,
                         const TuneConfig& config, std::vector<TuneRow>* rows,
                         const EvalProgress& progress = nullptr);

// The grid tune-filters searches for `kind` at `lookahead`.
std::vector<FilterParams> FilterGrid(FilterKind kind, int lookahead);

}  // namespace mocap
