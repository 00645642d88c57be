// mocap bench: the daemon's pipeline timed on a synthetic session.
//
// Throughput (default): the processing stages mocapd runs (service/pipeline/processor.h, built from the
// very ProcessorSetup a Daemon makes of the config) driven on one thread as fast as they go,
// with the synthetic rig's camera views fed in their simulated arrival order (their generation
// is not timed: it stands in for the detectors), and each output frame encoded for the wire as
// the publisher does. --live: a whole mocapd (source, processing and publisher threads) on the
// synthetic rig paced at --fps, with a subscriber measuring what arrives.
#include <spdlog/spdlog.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <map>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include <time.h>

#include "denoise/streaming_denoiser.h"
#include "ik/input_error.h"
#include "service/cli/commands.h"
#include "service/cli/progress.h"
#include "service/clients/cpp/client.h"
#include "service/clients/cpp/wire.h"
#include "service/clock.h"
#include "service/config.h"
#include "service/daemon.h"
#include "service/data_paths.h"
#include "service/logging.h"
#include "service/output/viewer/viewer_server.h"
#include "service/pipeline/pose_filter.h"
#include "service/pipeline/processor.h"
#include "service/pipeline/stats.h"
#include "service/sources/synthetic_source.h"

namespace mocap::cli {
namespace {

struct BenchArgs {
  int cameras = 8;
  int subjects = 1;
  int threads = 1;  // several subjects: threads for their IK (pipeline.subject_threads)
  bool fit_bones = false;  // several subjects: tracking.fit_bones
  int64_t frames = 3000;
  std::string json;
  std::string config;
  bool live = false;
  std::string viewer_listen;  // --live: serve the viewer there ("": none)
  double fps = 120.0;
  std::string filter;  // "": the config's, or one_euro where its model cannot run
  int lookahead = -1;  // -1: the config's
  bool allow_fps_mismatch = false;
  double camera_drop = -1;  // -1: the config's (input.synthetic.camera_drop)
  double jitter_ms = -1;    // -1: the config's (input.synthetic.jitter_ms)
  std::string detector;     // "": the config's (input.synthetic.detector, realistic)
  double noise_scale = -1;  // -1: the config's (input.synthetic.noise_scale)
};

// Peak resident set size of this process (VmHWM), MB; 0 when /proc is not there.
double PeakRssMb() {
  std::ifstream status("/proc/self/status");
  std::string line;
  while (std::getline(status, line))
    if (line.rfind("VmHWM:", 0) == 0) return std::stod(line.substr(6)) / 1024.0;  // kB
  return 0.0;
}

// CPU time of the whole process (ns), every thread.
int64_t ProcessCpuNs() {
  timespec t;
  clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &t);
  return static_cast<int64_t>(t.tv_sec) * 1000000000 + t.tv_nsec;
}

// CPU time of the calling thread (ns): preemption by other processes does not count.
int64_t ThreadCpuNs() {
  timespec t;
  clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return static_cast<int64_t>(t.tv_sec) * 1000000000 + t.tv_nsec;
}

// Per-stage samples (ns) -> {name: {p50_us, p99_us}}, in the order stages were first named.
class StageTimes {
 public:
  void Add(const std::string& stage, int64_t ns) {
    auto [it, fresh] = index_.try_emplace(stage, samples_.size());
    if (fresh) samples_.emplace_back(stage, std::vector<int64_t>{});
    samples_[it->second].second.push_back(ns);
  }
  nlohmann::ordered_json Json() {
    nlohmann::ordered_json out = nlohmann::ordered_json::object();
    for (auto& [name, samples] : samples_) {
      const size_t n = samples.size();
      const double p50 = Percentile(&samples, 50) / 1e3, p99 = Percentile(&samples, 99) / 1e3;
      out[name] = {{"p50_us", std::round(p50 * 10) / 10},
                   {"p99_us", std::round(p99 * 10) / 10},
                   {"samples", n}};
    }
    return out;
  }

 private:
  std::map<std::string, size_t> index_;
  std::vector<std::pair<std::string, std::vector<int64_t>>> samples_;
};

// The config the bench runs: the embedded default (or --config) with the synthetic rig at
// --cameras and the filter options applied.
Config BenchConfig(const BenchArgs& args) {
  Config config = args.config.empty() ? DefaultConfig() : LoadConfig(args.config);
  if (config.input.source != SourceKind::kSynthetic)
    throw InputError(config.source,
                     "field 'input.source': mocap bench runs the synthetic rig, not " +
                         std::string(SourceKindName(config.input.source)));
  config.input.synthetic.cameras = args.cameras;
  config.input.synthetic.loop = true;
  if (args.subjects > 1) {
    // Several performers (the bundled clips in turn), tracked as mocapd tracks them; one
    // spare place, as a clip that starts over is someone new while the one gone is dropped.
    const std::string clips[] = {BundledDataDir() + "/clips/walk_normal.bvh",
                                 BundledDataDir() + "/clips/wave_both_hands.bvh"};
    config.input.synthetic.clip = clips[0];
    config.input.synthetic.distractor_clip = "";
    config.input.synthetic.performers.clear();
    for (int i = 1; i < args.subjects; ++i) config.input.synthetic.performers.push_back({clips[i % 2], 1.0});
    config.input.synthetic.ghost_rate = 0.02;
    config.tracking.max_subjects = args.subjects + 1;
    // A subject's bone fits are once per subject, not per frame (and the bench's looping clips
    // make a new subject at every wrap): off unless asked for.
    config.tracking.fit_bones = args.fit_bones;
  }
  config.pipeline.subject_threads = args.threads;
  config.input.synthetic.max_frames = args.frames;
  if (args.camera_drop >= 0) config.input.synthetic.camera_drop = args.camera_drop;
  if (!args.detector.empty()) {
    const std::optional<SynthDetector> d = ParseSynthDetector(args.detector);
    if (!d) throw InputError("--detector", "'" + args.detector + "' is neither white nor realistic");
    config.input.synthetic.detector = *d;
  }
  if (args.noise_scale != -1) {
    if (!(args.noise_scale > 0.0) || !std::isfinite(args.noise_scale))
      throw InputError("--noise-scale", "must be a finite number > 0");
    config.input.synthetic.noise_scale = args.noise_scale;
  }
  config.recording.enabled = false;
  config.publish.data_endpoint = "tcp://127.0.0.1:*";
  config.publish.control_endpoint = "tcp://127.0.0.1:*";
  config.viewer.listen = args.viewer_listen;
  config.logging.level = "warn";
  config.logging.stats_interval_s = 0;
  config.logging.file.clear();
  if (!args.filter.empty()) config.filter.kind = args.filter;
  if (args.lookahead >= 0) config.filter.lookahead = args.lookahead;
  if (args.allow_fps_mismatch) config.filter.allow_fps_mismatch = true;
  return config;
}

// A model reads a stream at half the rate it was trained at or faster (the bundled one: 30 fps,
// so 15 fps and up): a live run at a lower rate without an explicit --filter times the One Euro
// filter instead, and says so.
void ChooseLiveFilter(const BenchArgs& args, double clip_fps, Config* config) {
  if (!args.filter.empty() || config->filter.kind != "model" || args.allow_fps_mismatch) return;
  if (FramesPerSample(args.fps, clip_fps) > 0) return;
  std::fprintf(stderr,
               "mocap bench: the model (trained at %.0f fps) runs at %.4g fps and up; timing the "
               "one_euro filter at %.0f fps (--filter model --allow-fps-mismatch to time the "
               "model anyway)\n",
               clip_fps, kMinFramesPerSample * clip_fps, args.fps);
  config->filter.kind = "one_euro";
}

nlohmann::ordered_json RunThroughput(const BenchArgs& args) {
  const Config config = BenchConfig(args);
  CheckConfig(config);
  // A Daemon builds the stages' setup from the config exactly as mocapd does (it binds and
  // starts nothing here); its own processor gets no filter so the model is loaded only once.
  Config shell = config;
  shell.filter = FilterConfig{};
  shell.filter.kind = "none";
  shell.input.synthetic.realtime = false;
  Daemon daemon(shell);
  ProcessorSetup setup = daemon.processor_setup();
  setup.filter = config.filter;

  SyntheticInputConfig synthetic = config.input.synthetic;
  synthetic.realtime = false;  // the simulated arrival times are the pipeline clock
  SyntheticSource source(synthetic,
                         MakeSyntheticRig(synthetic, config.skeleton.keypoint_map, RealtimeNs()));
  PipelineStatsCollector stats;
  for (const std::string& camera : source.cameras()) stats.RegisterCamera(camera);
  InputPool input_pool;

  StageTimes stages;
  std::string wire_bytes;
  std::unique_ptr<OutputFrame> spare;
  int64_t frames_out = 0;
  Processor processor(
      setup, &stats, [&] { return spare ? std::move(spare) : std::make_unique<OutputFrame>(); },
      [&](std::unique_ptr<OutputFrame> out) {
        const int64_t start = MonotonicNs();
        wire::EncodeMessage(wire::kTopicFrame, out->frame, &wire_bytes);
        const int64_t encode_ns = MonotonicNs() - start;
        const pb::StageLatency& l = out->frame.latency();
        if (args.subjects > 1) {
          stages.Add("associate", l.triangulate_ns());  // association and triangulation
          stages.Add("ik", l.ik_ns());                  // over the subjects
        } else if (out->frame.subjects_size() > 0 && out->frame.subjects(0).views() > 0) {
          stages.Add("triangulate", l.triangulate_ns());
          stages.Add("ik", l.ik_ns());
        }
        stages.Add("filter", l.filter_ns());
        stages.Add("encode", encode_ns);
        ++frames_out;
        spare = std::move(out);
      });
  std::fprintf(stderr, "mocap bench: %d cameras, %lld frames, filter %s (lookahead %d)\n",
               args.cameras, static_cast<long long>(args.frames), processor.filter_name().c_str(),
               processor.lookahead());

  ProgressBar progress;
  int64_t busy_ns = 0, busy_cpu_ns = 0, clock_ns = std::numeric_limits<int64_t>::min();
  const int64_t wall_start = MonotonicNs();
  // The views come in batches generated ahead (untimed), each then processed as a backlog is,
  // timed from its first view until its last frame's solves are done: with several subject
  // threads a set's solves go on beside the next set's association (Processor::Settle), so
  // only the whole batch's time is the pipeline's.
  constexpr size_t kBatchViews = 512;
  std::vector<std::unique_ptr<InputEvent>> batch;
  for (bool more = true; more;) {
    batch.clear();
    while (batch.size() < kBatchViews) {
      std::unique_ptr<InputEvent> event = source.NextView(&input_pool, &stats, nullptr);
      if (!event) {
        more = false;
        break;
      }
      batch.push_back(std::move(event));
    }
    const int64_t batch_start = MonotonicNs(), batch_start_cpu = ThreadCpuNs();
    for (std::unique_ptr<InputEvent>& event : batch) {
      // As the daemon's processing thread does with a simulated clock (Daemon::RunProcessing).
      clock_ns = std::max(clock_ns, event->camera.arrival_time_ns);
      event->arrival_ns = clock_ns;
      event->camera.arrival_time_ns = clock_ns;
      const uint64_t sets_before = stats.sets.load();
      const int64_t start = MonotonicNs(), start_cpu = ThreadCpuNs();
      event->received_ns = start;
      processor.Process(*event, clock_ns);
      const int64_t took = MonotonicNs() - start, took_cpu = ThreadCpuNs() - start_cpu;
      const uint64_t sets = stats.sets.load() - sets_before;
      // A view that completed no set: the assembler's work for one camera view. One that
      // completed exactly one set: a frame's whole way through the stages and the encoder
      // (several subject threads: its association, and the last set's solves finished).
      if (sets == 0) stages.Add("assembly_per_view", took);
      if (sets == 1) stages.Add("frame_total", took);
      if (sets == 1) stages.Add("frame_total_cpu", took_cpu);
    }
    processor.Settle();
    busy_ns += MonotonicNs() - batch_start;
    busy_cpu_ns += ThreadCpuNs() - batch_start_cpu;
    for (std::unique_ptr<InputEvent>& event : batch) input_pool.Release(std::move(event));
    progress.Update(static_cast<double>(frames_out), static_cast<double>(args.frames),
                    frames_out * 1e9 / std::max<int64_t>(1, busy_ns), "frames/s", -1, "bench");
  }
  const int64_t flush_start = MonotonicNs(), flush_start_cpu = ThreadCpuNs();
  processor.Flush();
  busy_ns += MonotonicNs() - flush_start;
  busy_cpu_ns += ThreadCpuNs() - flush_start_cpu;
  const double wall_s = (MonotonicNs() - wall_start) / 1e9;
  progress.Clear();
  if (frames_out == 0) throw std::runtime_error("no frame came out of the pipeline");

  nlohmann::ordered_json out;
  out["mode"] = "throughput";
  out["cameras"] = args.cameras;
  out["subjects"] = args.subjects;
  out["frames"] = frames_out;
  out["filter"] = processor.filter_name();
  out["lookahead"] = processor.lookahead();
  out["fps"] = std::round(frames_out * 1e10 / static_cast<double>(busy_ns)) / 10;
  // The same on this thread's CPU time: what other processes on the core took is left out.
  out["fps_cpu"] = std::round(frames_out * 1e10 / static_cast<double>(busy_cpu_ns)) / 10;
  out["pipeline_s"] = busy_ns / 1e9;
  out["wall_s"] = wall_s;  // also the synthetic rig's generation, not part of the pipeline
  out["stages"] = stages.Json();
  out["ik_failures"] = stats.ik_failures.load();
  out["ik_outlier_keypoints"] = stats.ik_outliers.load();
  out["incomplete_sets"] = stats.incomplete_sets.load();
  out["rss_mb"] = std::round(PeakRssMb() * 10) / 10;
  return out;
}

nlohmann::ordered_json RunLive(const BenchArgs& args) {
  Config config = BenchConfig(args);
  // The rig's clip rate decides the playback speed that makes --fps.
  const std::unique_ptr<SyntheticRig> probe =
      MakeSyntheticRig(config.input.synthetic, config.skeleton.keypoint_map, 0);
  const double clip_fps = 1.0 / probe->frame_time_s();
  config.input.synthetic.realtime = true;
  config.input.synthetic.speed = args.fps / clip_fps;
  // The rig's times run on the clip's clock, `speed` times faster on the wall: --jitter-ms is
  // wall-clock time at --fps.
  if (args.jitter_ms >= 0)
    config.input.synthetic.jitter_ms = args.jitter_ms * config.input.synthetic.speed;
  ChooseLiveFilter(args, clip_fps, &config);
  CheckConfig(config);
  spdlog::set_level(spdlog::level::warn);

  Daemon daemon(config);
  daemon.Bind();
  std::atomic<bool> stop{false};
  StageTimes stages;
  // compute: without the filter's lookahead wait; complete: sets with every camera (no wait
  // for a late or lost camera frame).
  std::vector<int64_t> latencies, compute, complete;
  latencies.reserve(static_cast<size_t>(args.frames));
  compute.reserve(static_cast<size_t>(args.frames));
  ClientCounters counters;
  std::string subscriber_error;
  std::thread subscriber([&] {
    try {
      ClientOptions options;
      options.data_endpoint = daemon.data_endpoint();
      options.control_endpoint = daemon.control_endpoint();
      options.receive_hwm = 1000;
      Client client(options);
      while (!stop.load()) {
        std::optional<ClientEvent> event = client.Next(20);
        if (!event) continue;
        if (event->kind != ClientEvent::kFrame) continue;
        const pb::Frame& frame = *event->frame;
        const pb::StageLatency& l = frame.latency();
        latencies.push_back(l.pipeline_ns());
        compute.push_back(l.pipeline_ns() - l.lookahead_ns());
        if (frame.subjects_size() > 0 &&
            frame.subjects(0).views() == static_cast<uint32_t>(args.cameras))
          complete.push_back(l.pipeline_ns() - l.lookahead_ns());
        stages.Add("assembly_wait", l.assembly_ns());
        stages.Add("triangulate", l.triangulate_ns());
        stages.Add("ik", l.ik_ns());
        stages.Add("filter", l.filter_ns());
        stages.Add("lookahead_wait", l.lookahead_ns());
        stages.Add("queue", l.queue_ns());
      }
      counters = client.counters();
    } catch (const std::exception& e) {
      subscriber_error = e.what();
    }
  });
  // Whatever ends this function, the subscriber is stopped and joined first.
  struct Joiner {
    std::atomic<bool>* stop;
    std::thread* thread;
    ~Joiner() {
      *stop = true;
      if (thread->joinable()) thread->join();
    }
  } joiner{&stop, &subscriber};
  daemon.Start();
  std::fprintf(stderr, "mocap bench --live: %d cameras at %.0f fps, %lld frames, filter %s%s\n",
               args.cameras, args.fps, static_cast<long long>(args.frames),
               config.filter.kind.c_str(),
               daemon.viewer() ? (", viewer " + daemon.viewer()->url()).c_str() : "");
  ProgressBar progress;
  const int64_t start = MonotonicNs(), start_cpu = ProcessCpuNs();
  const double expected_s = args.frames / args.fps;
  while (!daemon.WaitFinished(100)) {
    const double t = (MonotonicNs() - start) / 1e9;
    progress.Update(t, expected_s, daemon.stats().frames_out.load() / std::max(t, 1e-3), "frames/s",
                    -1, "live");
    if (t > expected_s * 3 + 30) {
      progress.Clear();
      throw std::runtime_error("the daemon did not finish " + std::to_string(args.frames) +
                               " frames in " + std::to_string(static_cast<int>(t)) + " s");
    }
  }
  const double elapsed_s = (MonotonicNs() - start) / 1e9;
  const double cpu_s = (ProcessCpuNs() - start_cpu) / 1e9;
  progress.Clear();
  std::this_thread::sleep_for(std::chrono::milliseconds(300));  // the last frames in flight
  stop = true;
  subscriber.join();
  if (!subscriber_error.empty()) throw std::runtime_error("subscriber: " + subscriber_error);
  const pb::PipelineStats s = daemon.stats().Stats(MonotonicNs());
  const int lookahead =
      daemon.config().filter.kind == "none" ? 0 : LookaheadFrames(config.filter, args.fps);
  daemon.Stop();
  if (latencies.empty()) throw std::runtime_error("the subscriber received no frame");

  nlohmann::ordered_json out;
  out["mode"] = "live";
  out["cameras"] = args.cameras;
  out["subjects"] = args.subjects;
  out["frames"] = s.frames_out();
  out["filter"] = config.filter.kind;
  out["lookahead"] = lookahead;
  out["fps"] = std::round(s.frames_out() / elapsed_s * 10) / 10;
  out["target_fps"] = args.fps;
  // The whole process (daemon threads, the subscriber, a viewer) while frames flowed: cores busy.
  out["cpu_percent"] = std::round(cpu_s / elapsed_s * 1000) / 10;
  if (daemon.viewer()) {
    const ViewerCounters v = daemon.viewer()->counters();
    out["viewer_frames_sent"] = v.frames_sent;
    out["viewer_frames_dropped"] = v.frames_dropped;
  }
  std::vector<int64_t> sorted = latencies;
  out["latency_p50_ms"] = std::round(Percentile(&sorted, 50) / 1e4) / 100;
  out["latency_p99_ms"] = std::round(Percentile(&sorted, 99) / 1e4) / 100;
  out["latency_max_ms"] = std::round(Percentile(&sorted, 100) / 1e4) / 100;
  // The same less the time a frame waited in the filter for its lookahead frames: the compute
  // (and late-camera) part of the latency.
  out["latency_no_lookahead_p50_ms"] = std::round(Percentile(&compute, 50) / 1e4) / 100;
  out["latency_no_lookahead_p99_ms"] = std::round(Percentile(&compute, 99) / 1e4) / 100;
  // And of those, the frames whose every camera arrived (the others waited for the missing
  // camera as long as the assembly's adaptive wait): the pipeline's compute and queueing alone.
  out["complete_sets"] = complete.size();
  out["latency_complete_p50_ms"] = std::round(Percentile(&complete, 50) / 1e4) / 100;
  out["latency_complete_p99_ms"] = std::round(Percentile(&complete, 99) / 1e4) / 100;
  // Frames lost anywhere between the rig and the subscriber: camera views the input queue
  // dropped, frames the output queue dropped, and sequence numbers the subscriber never saw.
  const uint64_t missed = counters.missed_frames;
  out["dropped"] = s.input_queue_drops() + missed;
  out["input_queue_drops"] = s.input_queue_drops();
  out["output_queue_drops"] = s.output_queue_drops();
  out["subscriber_missed"] = missed;
  out["received"] = latencies.size();
  out["incomplete_sets"] = s.incomplete_sets();
  out["stages"] = stages.Json();
  out["rss_mb"] = std::round(PeakRssMb() * 10) / 10;
  return out;
}

void PrintSummary(const nlohmann::ordered_json& r) {
  std::printf(
      "%s: %s cameras, %s frames, filter %s (lookahead %s): %.1f frames/s, peak RSS %.1f MB\n",
      r["mode"].get<std::string>().c_str(), r["cameras"].dump().c_str(), r["frames"].dump().c_str(),
      r["filter"].get<std::string>().c_str(), r["lookahead"].dump().c_str(), r["fps"].get<double>(),
      r["rss_mb"].get<double>());
  for (const auto& [name, s] : r["stages"].items())
    std::printf("  %-18s p50 %9.1f us   p99 %9.1f us\n", name.c_str(), s["p50_us"].get<double>(),
                s["p99_us"].get<double>());
  if (r.contains("latency_p50_ms"))
    std::printf(
        "  latency (last camera frame received -> published): p50 %.2f ms p99 %.2f ms "
        "(without the lookahead wait: p50 %.2f ms p99 %.2f ms; of those, sets with every camera: "
        "p50 %.2f ms p99 %.2f ms), dropped %s\n",
        r["latency_p50_ms"].get<double>(), r["latency_p99_ms"].get<double>(),
        r["latency_no_lookahead_p50_ms"].get<double>(),
        r["latency_no_lookahead_p99_ms"].get<double>(), r["latency_complete_p50_ms"].get<double>(),
        r["latency_complete_p99_ms"].get<double>(), r["dropped"].dump().c_str());
  if (r.contains("cpu_percent"))
    std::printf("  cpu: %.1f %% of one core (the whole process)%s\n",
                r["cpu_percent"].get<double>(),
                r.contains("viewer_frames_sent")
                    ? (", viewer: " + r["viewer_frames_sent"].dump() + " frames sent, " +
                       r["viewer_frames_dropped"].dump() + " dropped")
                          .c_str()
                    : "");
}

}  // namespace

void AddBenchCommands(CLI::App& app) {
  auto args = std::make_shared<BenchArgs>();
  CLI::App* bench = app.add_subcommand(
      "bench",
      "Time mocapd's pipeline on a synthetic session (the embedded default's rig, clip and "
      "keypoint map).\n"
      "Default: the processing stages (assembly, triangulation, IK, filter, wire encoding) on "
      "one thread as fast as they go; fps is frames per second of pipeline time (the rig's "
      "generation of camera views is not counted: it makes batches of 512 views ahead, each "
      "timed as a backlog until its last frame is out). Stages report p50/p99 in us: "
      "assembly_per_view (one camera view into the assembler), triangulate, ik, filter, encode, "
      "frame_total (the view that completes a frame, through every stage; --subjects > 1 with "
      "--threads > 1: its association, then the last frame's solves finished beside it, and "
      "while the last of those runs, some of its own), "
      "frame_total_cpu (the same on the thread's CPU clock: time other processes took the core "
      "is left out; so is fps_cpu, which counts the processing thread's CPU only).\n"
      "--live: a whole mocapd (source, processing, publisher threads) fed at --fps, with a "
      "subscriber; latency is last camera frame received -> frame published, including "
      "waits for late cameras and the lookahead.\n"
      "A model reads a stream at half the rate it was trained at or faster (the bundled one: "
      "30 fps, so 15 fps and up; at 60 fps its window samples 2 frames each, at 50 fps 1 2/3): "
      "with a config whose filter is a model, --live at a lower rate times the one_euro filter "
      "unless --filter says otherwise (--filter model --allow-fps-mismatch times the model at a "
      "rate it cannot read: its cost, not its output, is meaningful).\n"
      "Use taskset -c N for one core. Speed is machine-dependent; nothing is asserted.");
  bench->add_option("--cameras", args->cameras, "Synthetic cameras")
      ->check(CLI::Range(2, 32))
      ->capture_default_str();
  bench->add_option("--subjects", args->subjects,
                    "Performers in the synthetic rig (more than 1: the bundled clips in turn, "
                    "ghost detections, tracked with tracking.max_subjects = N + 1)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  bench->add_option("--threads", args->threads,
                    "Several subjects: threads for their IK solves (0: one per core)")
      ->capture_default_str();
  bench->add_flag("--fit-bones", args->fit_bones,
                  "Several subjects: fit each subject's bone lengths as mocapd does "
                  "(tracking.fit_bones; off by default: a one-off per subject, and the looping "
                  "clips make someone new at every wrap; applied at a fixed frame, the fits make "
                  "a faster-than-live run wait)");
  bench->add_option("--frames", args->frames, "Frames to run")
      ->check(CLI::Range(int64_t{1}, int64_t{1000000}))
      ->capture_default_str();
  bench->add_option("--json", args->json, "Write the figures as JSON to this file");
  bench->add_option("--config", args->config,
                    "mocapd config to take the rig and stage settings from (synthetic source; "
                    "default: the embedded default)");
  bench->add_flag("--live", args->live, "Run mocapd paced at --fps and measure latency and drops");
  bench->add_option("--viewer-listen", args->viewer_listen,
                    "--live: serve the live viewer on HOST:PORT (to measure its cost with a "
                    "browser connected; default: no viewer)");
  bench->add_option("--fps", args->fps, "Frame rate of --live")
      ->check(CLI::Range(1.0, 1000.0))
      ->capture_default_str();
  bench->add_option("--filter", args->filter,
                    "model, one_euro, butterworth, savgol, gaussian or none (default: the "
                    "config's; the embedded default's is model)");
  bench
      ->add_option("--lookahead", args->lookahead,
                   "Filter lookahead in frames (default: the config's, 4)")
      ->check(CLI::Range(0, 64));
  bench
      ->add_option("--camera-drop", args->camera_drop,
                   "Probability that the rig loses a camera frame (default: the config's, "
                   "0.005); a set with a camera missing waits for it as long as the assembly waits")
      ->check(CLI::Range(0.0, 1.0));
  bench
      ->add_option("--jitter-ms", args->jitter_ms,
                   "--live: standard deviation of the cameras' arrival jitter, wall-clock ms "
                   "(default: the config's 3 ms at the clip's 30 fps, scaled with the playback "
                   "speed: 0.75 ms at 120 fps); a lost camera is waited for 1.5x the spread "
                   "between a set's first and last camera")
      ->check(CLI::Range(0.0, 1000.0));
  bench->add_option("--detector", args->detector,
                    "Detector model of the rig: realistic or white (default: the config's, "
                    "realistic)");
  bench->add_option("--noise-scale", args->noise_scale,
                    "Multiplies every detector error (default: the config's, 1)");
  bench->add_flag("--allow-fps-mismatch", args->allow_fps_mismatch,
                  "Let the model run at a rate it cannot read (below half its own), a frame per "
                  "window sample");
  bench->callback([args] {
    if (args->subjects < 1 || args->subjects > 16)
      throw InputError("--subjects", std::to_string(args->subjects) + ": must be in 1..16");
    const nlohmann::ordered_json result = args->live ? RunLive(*args) : RunThroughput(*args);
    PrintSummary(result);
    if (!args->json.empty()) {
      std::ofstream file(args->json);
      file << result.dump(2) << "\n";
      if (!file) throw InputError(args->json, 0, "cannot write the JSON file");
    }
  });
}

}  // namespace mocap::cli
