#include "denoise/evaluation.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <fstream>
#include <mutex>
#include <nlohmann/json.hpp>
#include <thread>

#include "ik/input_error.h"
#include "ik/rotation.h"

namespace mocap {
namespace {

using nlohmann::json;

uint64_t Fnv1a(const std::string& s) {
  uint64_t h = 14695981039346656037ull;
  for (unsigned char c : s) {
    h ^= c;
    h *= 1099511628211ull;
  }
  return h;
}

json ParamsToJson(const FilterParams& p) {
  switch (p.kind) {
    case FilterKind::kOneEuro:
      return {{"min_cutoff_hz", p.min_cutoff_hz}, {"beta", p.beta}, {"d_cutoff_hz", p.d_cutoff_hz}};
    case FilterKind::kButterworth:
      return {{"order", p.order}, {"cutoff_hz", p.cutoff_hz}};
    case FilterKind::kSavgol:
      return {{"past", p.past}, {"degree", p.degree}};
    case FilterKind::kGaussian:
      return {{"sigma_frames", p.sigma_frames}, {"past", p.past}};
    case FilterKind::kNone:
      return json::object();
  }
  return json::object();
}

FilterParams ParamsFromJson(FilterKind kind, const json& j) {
  FilterParams p;
  p.kind = kind;
  p.min_cutoff_hz = j.value("min_cutoff_hz", p.min_cutoff_hz);
  p.beta = j.value("beta", p.beta);
  p.d_cutoff_hz = j.value("d_cutoff_hz", p.d_cutoff_hz);
  p.order = j.value("order", p.order);
  p.cutoff_hz = j.value("cutoff_hz", p.cutoff_hz);
  p.past = j.value("past", p.past);
  p.degree = j.value("degree", p.degree);
  p.sigma_frames = j.value("sigma_frames", p.sigma_frames);
  return p;
}

json NoiseToJson(const NoiseConfig& n, uint64_t seed) {
  return {{"random", RandomNoiseName(n.random)},
          {"sigma_max_deg", n.sigma_max_deg},
          {"spikes", n.spikes},
          {"max_spikes", n.max_spikes},
          {"spike_length_std_frames", n.spike_length_std_frames},
          {"min_spike_frames", n.min_spike_frames},
          {"block_frames", n.block_frames},
          {"spike_top_joint", n.spike_top_joint},
          {"seed", seed}};
}

}  // namespace

std::vector<CorruptedClip> CorruptClips(const MotionSet& set, const NoiseConfig& noise,
                                        uint64_t seed) {
  const ChannelLayout& layout = set.layout();
  const std::vector<AngleClip> donors = set.Donors();
  const int na = layout.num_angles();
  std::vector<CorruptedClip> out(set.clips().size());
  std::vector<double> angles;
  for (size_t i = 0; i < set.clips().size(); ++i) {
    const Clip& clip = set.clips()[i];
    const int frames = clip.motion.num_frames;
    CorruptedClip& c = out[i];
    angles = clip.angles;
    c.spike_mask.assign(static_cast<size_t>(frames) * na, 0);
    Rng rng;
    rng.Seed(seed, Fnv1a(clip.name));
    c.record = CorruptAngles(layout, noise, donors, static_cast<int>(i), angles.data(), frames, 0,
                             c.spike_mask.data(), rng);
    c.channels = clip.motion.values;
    for (int t = 0; t < frames; ++t) {
      layout.AnglesToFrame(angles.data() + static_cast<size_t>(t) * na,
                           c.channels.data() + static_cast<size_t>(t) * layout.num_channels);
    }
  }
  return out;
}

TunedFilters TunedFilters::Defaults() {
  TunedFilters t;
  t.zero_phase.kind = FilterKind::kButterworth;
  t.zero_phase.order = 2;
  t.zero_phase.cutoff_hz = 4.0;
  return t;
}

void TunedFilters::Set(FilterKind kind, int lookahead, const FilterParams& params,
                       double angle_rmse_deg) {
  entries_[kind][lookahead] = {params, angle_rmse_deg};
}

bool TunedFilters::Has(FilterKind kind) const { return entries_.count(kind) > 0; }

FilterParams TunedFilters::Get(FilterKind kind, int lookahead) const {
  const auto it = entries_.find(kind);
  if (it == entries_.end() || it->second.empty()) {
    // Untuned fallbacks, near what tune-filters finds for the paper's noise.
    FilterParams p;
    p.kind = kind;
    p.min_cutoff_hz = 2.0;
    p.order = 1;
    p.cutoff_hz = 2.0;
    p.past = lookahead + 4;
    p.degree = 1;
    p.sigma_frames = 3.0;
    p.past = kind == FilterKind::kGaussian ? 0 : p.past;
    return p;
  }
  const auto& by_l = it->second;
  auto e = by_l.upper_bound(lookahead);
  if (e == by_l.begin()) return e->second.params;
  return std::prev(e)->second.params;
}

int TunedFilters::TunedFrames(int frames, double stream_fps) const {
  return static_cast<int>(std::lround(frames * fps / stream_fps));
}

FilterParams TunedFilters::GetAt(FilterKind kind, int lookahead, double stream_fps) const {
  FilterParams p = Get(kind, TunedFrames(lookahead, stream_fps));
  const double k = stream_fps / fps;
  if (k != 1.0) {
    p.past = static_cast<int>(std::lround(p.past * k));  // Gaussian's 0 (3 sigma) stays 0
    p.sigma_frames *= k;
  }
  return p;
}

TunedFilters TunedFilters::Load(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw InputError(path, "cannot read the tuned filter file");
  TunedFilters t = Defaults();
  try {
    const json j = json::parse(in);
    t.fps = j.value("fps", 30.0);
    if (!(t.fps > 0 && t.fps <= 1000))
      throw InputError(path, "fps: must lie in (0, 1000], is " + std::to_string(t.fps));
    for (const auto& [name, by_l] : j.at("filters").items()) {
      const auto kind = ParseFilterKind(name);
      if (!kind) throw InputError(path, "unknown filter '" + name + "'");
      for (const auto& [l, params] : by_l.items()) {
        FilterParams p = ParamsFromJson(*kind, params);
        p.Check(t.fps);
        t.Set(*kind, std::stoi(l), p, params.value("angle_rmse_deg", -1.0));
      }
    }
    if (j.contains("zero_phase"))
      t.zero_phase = ParamsFromJson(FilterKind::kButterworth, j.at("zero_phase"));
  } catch (const json::exception& e) {
    throw InputError(path, std::string("bad tuned filter file: ") + e.what());
  }
  return t;
}

void TunedFilters::Save(const std::string& path, const std::string& extra_json) const {
  json j = json::parse(extra_json);
  json filters = json::object();
  for (const auto& [kind, by_l] : entries_) {
    json k = json::object();
    for (const auto& [l, e] : by_l) {
      json p = ParamsToJson(e.params);
      if (e.angle_rmse_deg >= 0) p["angle_rmse_deg"] = e.angle_rmse_deg;
      k[std::to_string(l)] = p;
    }
    filters[FilterName(kind)] = k;
  }
  j["filters"] = filters;
  j["zero_phase"] = ParamsToJson(zero_phase);
  j["fps"] = fps;
  std::ofstream out(path);
  if (!out) throw InputError(path, "cannot write");
  out << j.dump(2) << "\n";
}

std::string EvalReport::ToJson() const {
  json results = json::array();
  for (const EvalRow& r : rows) {
    results.push_back({{"method", r.method},
                       {"lookahead", r.lookahead},
                       {"angle_rmse_deg", r.metrics.angle_rmse_deg},
                       {"geodesic_deg", r.metrics.geodesic_deg},
                       {"mpjpe_mm", r.metrics.mpjpe_mm},
                       {"accel_mm", r.metrics.accel_mm},
                       {"spike_angle_rmse_deg", r.metrics.spike_angle_rmse_deg}});
  }
  json j = {{"data", {{"files", files}, {"frames", frames}}},
            {"noise", NoiseToJson(noise, seed)},
            {"results", results}};
  return j.dump(2);
}

DenoiseMetrics RunStreaming(const MotionSet& set, const std::vector<CorruptedClip>& clips,
                            const StreamingConfig& config,
                            std::shared_ptr<const DenoiserModel> model, double units_to_mm,
                            int threads, bool angles_only,
                            std::vector<std::vector<double>>* outputs,
                            const std::function<void(int)>& clip_done) {
  const int n = static_cast<int>(clips.size());
  const int C = set.layout().num_channels;
  if (outputs) outputs->assign(n, {});
  const int workers =
      config.backend == StreamingConfig::Backend::kModel ? 1 : std::max(1, std::min(threads, n));
  std::vector<MetricsAccumulator> acc(
      workers, MetricsAccumulator(set.skeleton(), set.layout(), units_to_mm, angles_only));
  std::atomic<int> next{0};
  std::mutex done_mutex;
  auto work = [&](int w) {
    StreamingDenoiser denoiser(set.skeleton(), config, model);
    const int lanes = config.max_subjects;
    struct Lane {
      int clip = -1;
      int t = 0;
      int64_t base = 0;  // the denoiser's frame counter at the clip's start
      std::vector<double> estimate, out;
    };
    std::vector<Lane> lane(lanes);
    std::vector<StreamInput> inputs(lanes);
    std::vector<StreamOutput> outs(lanes);
    std::vector<int64_t> pushed(lanes, 0);
    for (int k = 0; k < lanes; ++k) {
      lane[k].out.assign(C, 0.0);
      outs[k].channels = lane[k].out.data();
    }
    int active = 0;
    auto refill = [&](int k) {
      const int c = next++;
      if (c >= n) {
        lane[k].clip = -1;
        return;
      }
      lane[k].clip = c;
      lane[k].t = 0;
      lane[k].base = pushed[k];
      lane[k].estimate.assign(clips[c].channels.size(), 0.0);
      ++active;
    };
    for (int k = 0; k < lanes; ++k) refill(k);
    while (active > 0) {
      for (int k = 0; k < lanes; ++k) {
        Lane& l = lane[k];
        inputs[k] = StreamInput{};
        if (l.clip < 0) continue;
        const int frames = set.clips()[l.clip].motion.num_frames;
        if (l.t < frames) {
          inputs[k].kind = StreamInputKind::kFrame;
          inputs[k].channels = clips[l.clip].channels.data() + static_cast<size_t>(l.t) * C;
          inputs[k].reset = l.t == 0;
          ++l.t;
          ++pushed[k];
        } else {
          inputs[k].kind = StreamInputKind::kFlush;
        }
      }
      denoiser.Push(inputs, outs);
      for (int k = 0; k < lanes; ++k) {
        Lane& l = lane[k];
        if (l.clip < 0) continue;
        if (outs[k].ready) {
          const int64_t local = outs[k].frame - l.base;
          MOCAP_CHECK(local >= 0 && local < set.clips()[l.clip].motion.num_frames);
          std::copy(l.out.begin(), l.out.end(), l.estimate.begin() + local * C);
        }
        const int frames = set.clips()[l.clip].motion.num_frames;
        if (l.t >= frames && denoiser.waiting(k) == 0) {
          const Clip& clip = set.clips()[l.clip];
          acc[w].AddClip(clip.motion.values.data(), l.estimate.data(),
                         clips[l.clip].spike_mask.data(), frames);
          if (outputs) (*outputs)[l.clip] = std::move(l.estimate);
          if (clip_done) {
            std::lock_guard<std::mutex> lock(done_mutex);
            clip_done(l.clip);
          }
          --active;
          refill(k);
        }
      }
    }
  };
  std::vector<std::thread> pool;
  for (int w = 1; w < workers; ++w) pool.emplace_back(work, w);
  work(0);
  for (std::thread& t : pool) t.join();
  for (int w = 1; w < workers; ++w) acc[0].Merge(acc[w]);
  return acc[0].Result();
}

namespace {

StreamingConfig FilterStreaming(const FilterParams& params, int lookahead, double fps) {
  StreamingConfig c;
  c.backend = StreamingConfig::Backend::kFilter;
  c.filter = params;
  c.lookahead = lookahead;
  c.window = std::max(16, lookahead + 1);
  c.fps = fps;
  c.max_subjects = 1;
  return c;
}

// Offline zero-phase Butterworth on every angle (unwrapped), root channels untouched.
DenoiseMetrics RunZeroPhase(const MotionSet& set, const std::vector<CorruptedClip>& clips,
                            const FilterParams& p, double units_to_mm, bool angles_only) {
  MetricsAccumulator acc(set.skeleton(), set.layout(), units_to_mm, angles_only);
  const ChannelLayout& layout = set.layout();
  const int C = layout.num_channels;
  const double fps = 1.0 / set.frame_time_s();
  for (size_t i = 0; i < clips.size(); ++i) {
    const int frames = set.clips()[i].motion.num_frames;
    std::vector<double> est = clips[i].channels;
    for (int a = 0; a < layout.num_angles(); ++a) {
      double* v = est.data() + layout.angle_channels[a];
      UnwrapDeg(v, frames, C);
      FiltFiltZeroPhase(p.order, p.cutoff_hz, fps, v, frames, C);
    }
    acc.AddClip(set.clips()[i].motion.values.data(), est.data(), clips[i].spike_mask.data(),
                frames);
  }
  return acc.Result();
}

}  // namespace

EvalReport EvaluateDenoise(const MotionSet& set, const EvalConfig& config,
                           std::shared_ptr<const DenoiserModel> model,
                           const EvalProgress& progress) {
  config.noise.Check();
  EvalReport report;
  report.files = static_cast<int>(set.clips().size());
  report.frames = set.total_frames();
  report.noise = config.noise;
  report.seed = config.seed;
  const double fps = 1.0 / set.frame_time_s();
  const std::vector<CorruptedClip> clips = CorruptClips(set, config.noise, config.seed);
  const int methods = 1 + static_cast<int>(config.filters.size() * config.lookaheads.size()) +
                      (config.zero_phase ? 1 : 0) +
                      (model ? static_cast<int>(config.lookaheads.size()) : 0);
  int done = 0;
  auto step = [&](const std::string& what) {
    if (progress) progress(what, done, methods);
  };
  {
    step("noisy");
    MetricsAccumulator acc(set.skeleton(), set.layout(), config.units_to_mm);
    for (size_t i = 0; i < clips.size(); ++i) {
      acc.AddClip(set.clips()[i].motion.values.data(), clips[i].channels.data(),
                  clips[i].spike_mask.data(), set.clips()[i].motion.num_frames);
    }
    report.rows.push_back({"noisy", 0, acc.Result()});
    ++done;
  }
  for (FilterKind kind : config.filters) {
    for (int l : config.lookaheads) {
      step(FilterName(kind) + " L=" + std::to_string(l));
      StreamingConfig c = FilterStreaming(config.tuned.Get(kind, l), l, fps);
      c.max_gap_frames = config.max_gap_frames;
      report.rows.push_back(
          {FilterName(kind), l,
           RunStreaming(set, clips, c, nullptr, config.units_to_mm, config.threads)});
      ++done;
    }
  }
  if (config.zero_phase) {
    step("butterworth zero phase");
    report.rows.push_back(
        {"butterworth_zero_phase", -1,
         RunZeroPhase(set, clips, config.tuned.zero_phase, config.units_to_mm, false)});
    ++done;
  }
  if (model) {
    SetTorchThreads(config.threads);
    for (int l : config.lookaheads) {
      StreamingConfig c;
      c.backend = StreamingConfig::Backend::kModel;
      c.lookahead = l;
      c.fps = fps;
      c.max_subjects = config.lanes;
      c.max_gap_frames = config.max_gap_frames;
      c.ensemble = config.ensemble;
      const int total = static_cast<int>(clips.size());
      int clip_count = 0;
      const std::string what = "model L=" + std::to_string(l);
      report.rows.push_back(
          {"model", l,
           RunStreaming(set, clips, c, model, config.units_to_mm, config.threads, false, nullptr,
                        [&](int) {
                          ++clip_count;
                          if (progress)
                            progress(what, done + static_cast<double>(clip_count) / total, methods);
                        })});
      ++done;
    }
  }
  step("done");
  return report;
}

std::vector<FilterParams> FilterGrid(FilterKind kind, int lookahead) {
  std::vector<FilterParams> grid;
  FilterParams p;
  p.kind = kind;
  switch (kind) {
    case FilterKind::kOneEuro:
      for (double mc : {0.25, 0.5, 0.75, 1.0, 1.5, 2.0, 3.0, 4.0, 6.0}) {
        for (double beta : {0.0, 0.001, 0.003, 0.01, 0.03, 0.1}) {
          p.min_cutoff_hz = mc;
          p.beta = beta;
          p.d_cutoff_hz = 1.0;
          grid.push_back(p);
        }
      }
      break;
    case FilterKind::kButterworth:
      for (int order : {1, 2, 4}) {
        for (double fc : {0.75, 1.0, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0}) {
          p.order = order;
          p.cutoff_hz = fc;
          grid.push_back(p);
        }
      }
      break;
    case FilterKind::kSavgol:
      for (int past : {0, 1, 2, 3, 4, 5, 6, 8, 10, 12, 16}) {
        for (int degree : {0, 1, 2, 3}) {
          if (degree > 0 && past + lookahead + 1 <= degree + 1)
            continue;  // would interpolate: no smoothing
          p.past = past;
          p.degree = degree;
          grid.push_back(p);
        }
      }
      break;
    case FilterKind::kGaussian:
      for (double s : {0.5, 0.75, 1.0, 1.25, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0}) {
        p.sigma_frames = s;
        p.past = 0;
        grid.push_back(p);
      }
      break;
    case FilterKind::kNone:
      grid.push_back(p);
      break;
  }
  return grid;
}

std::vector<CorruptedClip> PipelineClips(const MotionSet& set) {
  const ChannelLayout& layout = set.layout();
  const int na = layout.num_angles();
  std::vector<CorruptedClip> out(set.clips().size());
  for (size_t i = 0; i < set.clips().size(); ++i) {
    const Clip& clip = set.clips()[i];
    MOCAP_CHECK(!clip.pipeline_angles.empty());
    const std::vector<double>& angles = clip.pipeline_angles[0];
    const int frames = clip.motion.num_frames;
    CorruptedClip& c = out[i];
    c.channels = clip.motion.values;
    c.spike_mask.assign(static_cast<size_t>(frames) * na, 0);
    for (int t = 0; t < frames; ++t) {
      layout.AnglesToFrame(angles.data() + static_cast<size_t>(t) * na,
                           c.channels.data() + static_cast<size_t>(t) * layout.num_channels);
    }
  }
  return out;
}

TunedFilters TuneFilters(const MotionSet& set, const TuneConfig& config, std::vector<TuneRow>* rows,
                         const EvalProgress& progress) {
  config.noise.Check();
  return TuneFilters(set, CorruptClips(set, config.noise, config.seed), config, rows, progress);
}

TunedFilters TuneFilters(const MotionSet& set, const std::vector<CorruptedClip>& clips,
                         const TuneConfig& config, std::vector<TuneRow>* rows,
                         const EvalProgress& progress) {
  MOCAP_CHECK(clips.size() == set.clips().size());
  const double fps = 1.0 / set.frame_time_s();
  TunedFilters tuned = TunedFilters::Defaults();
  double total = 0, done = 0;
  for (FilterKind kind : config.filters) {
    // One Euro is causal: its output at lookahead L is its L=0 output, delayed.
    const int ls = kind == FilterKind::kOneEuro ? 1 : static_cast<int>(config.lookaheads.size());
    for (int i = 0; i < ls; ++i) total += FilterGrid(kind, config.lookaheads[i]).size();
  }
  if (config.zero_phase) total += FilterGrid(FilterKind::kButterworth, 0).size();
  // Each candidate's metrics; the score is its MPJPE (by_mpjpe) or angle RMSE.
  auto score_of = [&](const DenoiseMetrics& m) {
    return config.by_mpjpe ? m.mpjpe_mm : m.angle_rmse_deg;
  };
  auto best_of = [&](const std::vector<FilterParams>& grid,
                     const std::function<DenoiseMetrics(const FilterParams&)>& run,
                     const std::string& what, FilterParams* best) {
    DenoiseMetrics best_metrics;
    double best_score = INFINITY;
    for (const FilterParams& p : grid) {
      if (progress) progress(what, done, total);
      const DenoiseMetrics m = run(p);
      ++done;
      if (score_of(m) < best_score) {
        best_score = score_of(m);
        best_metrics = m;
        *best = p;
      }
    }
    return best_metrics;
  };
  const bool angles_only = !config.by_mpjpe;
  auto row = [&](FilterKind kind, int l, const FilterParams& p, const DenoiseMetrics& m,
                 int candidates) {
    if (rows)
      rows->push_back({kind, l, p, m.angle_rmse_deg, candidates,
                       config.by_mpjpe ? m.mpjpe_mm : -1.0});
  };
  for (FilterKind kind : config.filters) {
    FilterParams causal_best;
    DenoiseMetrics causal_metrics;
    for (size_t i = 0; i < config.lookaheads.size(); ++i) {
      const int l = config.lookaheads[i];
      FilterParams best;
      DenoiseMetrics metrics;
      if (kind == FilterKind::kOneEuro && i > 0) {
        best = causal_best;
        metrics = causal_metrics;
      } else {
        metrics = best_of(
            FilterGrid(kind, l),
            [&](const FilterParams& p) {
              return RunStreaming(set, clips, FilterStreaming(p, l, fps), nullptr, 10.0,
                                  config.threads, angles_only);
            },
            FilterName(kind) + " L=" + std::to_string(l), &best);
        causal_best = best;
        causal_metrics = metrics;
      }
      tuned.Set(kind, l, best, metrics.angle_rmse_deg);
      row(kind, l, best, metrics, static_cast<int>(FilterGrid(kind, l).size()));
    }
  }
  if (config.zero_phase) {
    FilterParams best;
    const DenoiseMetrics metrics = best_of(
        FilterGrid(FilterKind::kButterworth, 0),
        [&](const FilterParams& p) { return RunZeroPhase(set, clips, p, 10.0, angles_only); },
        "butterworth zero phase", &best);
    tuned.zero_phase = best;
    row(FilterKind::kButterworth, -1, best, metrics,
        static_cast<int>(FilterGrid(FilterKind::kButterworth, 0).size()));
  }
  if (progress) progress("done", total, total);
  return tuned;
}

}  // namespace mocap
