#include "service/config.h"

#include <yaml-cpp/yaml.h>

#include <filesystem>
#include <limits>
#include <sstream>

#include "ik/bvh.h"
#include "ik/input_error.h"
#include "ik/keypoint_layout.h"
#include "service/config_reader.h"
#include "service/data_paths.h"

namespace mocap {
namespace {

constexpr double kInf = std::numeric_limits<double>::max();
constexpr int kIntMax = std::numeric_limits<int>::max();

const char kDefaultYaml[] =
    R"(# mocapd's embedded default: the synthetic rig plays the bundled walk clip (looping)
# through 8 simulated cameras; the pipeline triangulates, fits the skeleton, filters with
# the bundled model (4 frames of lookahead; `kind: butterworth` for the classical filter
# tuned on the chain's output, which needs no libtorch) and publishes on loopback; the live
# 3D viewer is at http://127.0.0.1:8080/.
input:
  source: synthetic
  layout: HALPE_26
  synthetic:
    clip: "${MOCAP_DATA}/clips/walk_normal.bvh"
    distractor_clip: "${MOCAP_DATA}/clips/wave_both_hands.bvh"
    loop: true
    cameras: 8
    seed: 1
    detector: realistic
    noise_scale: 1.0
skeleton:
  bvh: "${MOCAP_DATA}/clips/walk_normal.bvh"
  keypoint_map: "${MOCAP_DATA}/keypoint_maps/bandai_namco_halpe26.yaml"
  subject: actor
filter:
  kind: model
  lookahead: 4
publish:
  data_endpoint: tcp://127.0.0.1:5570
  control_endpoint: tcp://127.0.0.1:5571
viewer:
  listen: "127.0.0.1:8080"
logging:
  level: info
  stats_interval_s: 5
)";

// The realistic detector's parameters (capture/synthetic_rig.h), each refused out of range
// with its field's name.
void ReadRealistic(ConfigNode n, SynthNoiseConfig* c) {
  n.GetDouble("error_height_frac", &c->error_height_frac, 1e-6, 1);
  ConfigNode f = n.Child("keypoint_factors");
  SynthKeypointFactors& k = c->keypoint_factors;
  for (const auto& [key, value] :
       {std::pair{"face", &k.face}, {"shoulder", &k.shoulder}, {"elbow", &k.elbow},
        {"wrist", &k.wrist}, {"hip", &k.hip}, {"knee", &k.knee}, {"ankle", &k.ankle},
        {"foot", &k.foot}})
    f.GetDouble(key, value, 0, 100);
  f.CheckKnown();
  n.GetDouble("drift_share", &c->drift_share, 0, 1);
  n.GetDouble("drift_time_s", &c->drift_time_s, 1e-4, 1000);
  n.GetDouble("offset_front_frac", &c->offset_front_frac, 0, 1);
  n.GetDouble("offset_back_frac", &c->offset_back_frac, 0, 1);
  n.GetDouble("gross_rate", &c->gross_rate, 0, 1);
  n.GetInt("gross_max_frames", &c->gross_max_frames, 1, 10000);
  n.GetDouble("gross_min_frac", &c->gross_min_frac, 0, 10);
  n.GetDouble("gross_max_frac", &c->gross_max_frac, 0, 10);
  if (c->gross_max_frac < c->gross_min_frac)
    n.Fail("gross_max_frac", "must not be below gross_min_frac");
  n.GetDouble("occluded_drop_prob", &c->occluded_drop_prob, 0, 1);
  n.GetDouble("occluded_error_factor", &c->occluded_error_factor, 0, 100);
  n.GetDouble("occluded_confidence_factor", &c->occluded_confidence_factor, 0, 1);
  n.GetDouble("torso_radius_m", &c->torso_radius_m, 0, 10);
  n.GetDouble("limb_radius_m", &c->limb_radius_m, 0, 10);
  n.GetDouble("confidence_mean", &c->confidence_mean, 0, 1);
  n.GetDouble("confidence_spread", &c->confidence_spread, 0, 1);
  n.GetDouble("confidence_error_slope", &c->confidence_error_slope, 0, 1);
  n.CheckKnown();
}

void ReadSynthetic(ConfigNode n, SyntheticInputConfig* c) {
  n.GetPath("clip", &c->clip, true);
  n.GetPath("distractor_clip", &c->distractor_clip, true);
  n.GetBool("loop", &c->loop);
  n.GetBool("realtime", &c->realtime);
  n.GetDouble("speed", &c->speed, 0.01, 100);
  n.GetInt("cameras", &c->cameras, 2, 32);
  n.GetUint64("seed", &c->seed);
  std::string detector;
  if (n.GetChoice("detector", &detector, {"white", "realistic"}))
    c->detector = *ParseSynthDetector(detector);
  n.GetDouble("noise_scale", &c->noise_scale, 1e-6, 1000);
  ReadRealistic(n.Child("realistic"), &c->realistic);
  n.GetDouble("noise_px", &c->noise_px, 0, 100);
  n.GetDouble("dropout", &c->dropout, 0, 1);
  n.GetDouble("swap_probability", &c->swap_probability, 0, 1);
  n.GetDouble("spike_rate", &c->spike_rate, 0, 1);
  n.GetDouble("camera_drop", &c->camera_drop, 0, 1);
  n.GetDouble("latency_ms", &c->latency_ms, 0, 10000);
  n.GetDouble("jitter_ms", &c->jitter_ms, 0, 1000);
  n.GetInt("max_frames", &c->max_frames, 0, std::numeric_limits<int64_t>::max());
  std::vector<ConfigNode> performers = n.ChildList("performers");
  if (n.Has("performers")) c->performers.clear();
  for (ConfigNode& p : performers) {
    SyntheticInputConfig::Performer performer;
    if (!p.GetPath("clip", &performer.clip, true)) p.Fail("clip", "required");
    p.GetDouble("body_scale", &performer.body_scale, 0.3, 3.0);
    p.CheckKnown();
    c->performers.push_back(std::move(performer));
  }
  n.GetDouble("ghost_rate", &c->ghost_rate, 0, 1);
  n.CheckKnown();
}

void ReadZmq(ConfigNode n, ZmqInputConfig* c) {
  std::vector<ConfigNode> cameras = n.ChildList("cameras");
  if (n.Has("cameras")) c->cameras.clear();
  for (ConfigNode& cam : cameras) {
    ZmqCameraInput in;
    if (!cam.GetString("name", &in.name) || in.name.empty()) cam.Fail("name", "required");
    if (!cam.GetString("endpoint", &in.endpoint) || in.endpoint.empty())
      cam.Fail("endpoint", "required (the detector's PUB endpoint, e.g. tcp://10.0.0.5:6000)");
    if (in.endpoint.find("://") == std::string::npos)
      cam.Fail("endpoint", "'" + in.endpoint + "' is not a ZeroMQ endpoint (transport://address)");
    cam.CheckKnown();
    c->cameras.push_back(std::move(in));
  }
  n.GetInt("max_message_bytes", &c->max_message_bytes, 256, int64_t{1} << 30);
  n.GetInt("receive_hwm", &c->receive_hwm, 1, 1000000);
  n.CheckKnown();
}

void ReadReplay(ConfigNode n, ReplayInputConfig* c) {
  std::vector<std::string> files;
  if (n.GetStringList("files", &files)) {
    c->files.clear();
    for (const std::string& f : files) {
      std::filesystem::path p(f);
      if (p.is_relative() && !n.dir().empty()) p = std::filesystem::path(n.dir()) / p;
      std::error_code ec;
      if (!std::filesystem::exists(p, ec))
        n.Fail("files", (ec && ec != std::errc::no_such_file_or_directory ? "cannot read "
                                                                            : "no such file: ") +
                            p.lexically_normal().string() +
                            (ec && ec != std::errc::no_such_file_or_directory
                                 ? ": " + ec.message()
                                 : std::string()));
      c->files.push_back(p.lexically_normal().string());
    }
  }
  n.GetBool("fast", &c->fast);
  n.GetDouble("speed", &c->speed, 0.01, 1000);
  n.GetBool("loop", &c->loop);
  n.CheckKnown();
}

void ReadOpenPose(ConfigNode n, OpenPoseInputConfig* c) {
  n.GetPath("dir", &c->dir, true);
  n.GetDouble("fps", &c->fps, 1, 1000);
  n.GetBool("realtime", &c->realtime);
  n.CheckKnown();
}

void ReadBvhInput(ConfigNode n, BvhInputConfig* c) {
  n.GetPath("clip", &c->clip, true);
  n.GetBool("loop", &c->loop);
  n.GetDouble("speed", &c->speed, 0.01, 100);
  n.GetBool("realtime", &c->realtime);
  n.CheckKnown();
}

void ReadInput(ConfigNode n, InputConfig* c) {
  std::string source;
  if (n.GetChoice("source", &source, {"synthetic", "zmq", "replay", "openpose", "bvh"})) {
    if (source == "synthetic") c->source = SourceKind::kSynthetic;
    if (source == "zmq") c->source = SourceKind::kZmq;
    if (source == "replay") c->source = SourceKind::kReplay;
    if (source == "openpose") c->source = SourceKind::kOpenPose;
    if (source == "bvh") c->source = SourceKind::kBvh;
  }
  n.GetPath("calibration", &c->calibration, true);
  if (n.GetString("layout", &c->layout) && FindKeypointLayout(c->layout) == nullptr)
    n.Fail("layout", "unknown layout '" + c->layout + "' (known: " + KnownKeypointLayouts() + ")");
  n.GetChoice("assembly", &c->assembly, {"frame_number", "timestamp"});
  n.GetDouble("assembly_timeout_frames", &c->assembly_timeout_frames, 0.1, 100);
  n.GetBool("assembly_adaptive_timeout", &c->assembly_adaptive_timeout);
  n.GetDouble("assembly_min_timeout_ms", &c->assembly_min_timeout_ms, 0, 10000);
  n.GetInt("assembly_max_pending", &c->assembly_max_pending, 1, 1024);
  n.GetDouble("fps", &c->fps, 0, 1000);
  ReadSynthetic(n.Child("synthetic"), &c->synthetic);
  ReadZmq(n.Child("zmq"), &c->zmq);
  ReadReplay(n.Child("replay"), &c->replay);
  ReadOpenPose(n.Child("openpose"), &c->openpose);
  ReadBvhInput(n.Child("bvh"), &c->bvh);
  n.CheckKnown();
}

void ReadSkeleton(ConfigNode n, SkeletonConfig* c) {
  n.GetPath("bvh", &c->bvh, true);
  n.GetPath("keypoint_map", &c->keypoint_map, true);
  if (n.GetString("subject", &c->subject)) {
    if (c->subject.empty() || c->subject.find_first_of(" \t\n/") != std::string::npos ||
        c->subject.find('\0') != std::string::npos)
      n.Fail("subject", "must be a non-empty name without spaces or '/'");
  }
  n.GetChoice("world_up", &c->world_up, {"y", "z"});
  n.GetChoice("units", &c->units, {"", "m", "cm", "mm"});
  n.GetStringMap("humanoid_bones", &c->humanoid_bones);
  n.CheckKnown();
}

void ReadTriangulation(ConfigNode n, TriangulationConfig* c) {
  n.GetDouble("min_confidence", &c->min_confidence, 0, 1);
  n.GetDouble("max_reprojection_error_px", &c->max_reprojection_error_px, 0.01, 1e6);
  n.GetInt("min_views", &c->min_views, 2, 32);
  n.CheckKnown();
}

void ReadTracking(ConfigNode n, TrackingConfig* c) {
  n.GetInt("max_subjects", &c->max_subjects, 1, 64);
  n.GetString("name_prefix", &c->name_prefix);
  n.GetInt("confirm_frames", &c->confirm_frames, 1, 1000);
  n.GetInt("confirm_views", &c->confirm_views, 0, 32);
  n.GetInt("tentative_max_misses", &c->tentative_max_misses, 0, 1000);
  n.GetInt("drop_frames", &c->drop_frames, 1, 100000);
  n.GetDouble("reacquire_s", &c->reacquire_s, 0, 3600);
  n.GetDouble("reacquire_radius_m", &c->reacquire_radius_m, 0, 100);
  n.GetInt("min_views", &c->min_views, 2, 32);
  n.GetInt("min_keypoints", &c->min_keypoints, 3, 1000);
  n.GetDouble("gate_m", &c->gate_m, 1e-3, 10);
  n.GetDouble("gate_growth_m", &c->gate_growth_m, 0, 10);
  n.GetDouble("pair_gate_m", &c->pair_gate_m, 1e-3, 10);
  n.GetDouble("duplicate_radius_m", &c->duplicate_radius_m, 0, 10);
  n.GetDouble("empty_view_share", &c->empty_view_share, 1e-3, 1);
  n.GetBool("fit_bones", &c->fit_bones);
  n.CheckKnown();
}

void ReadIk(ConfigNode n, IkConfig* c) {
  n.GetChoice("robust_loss", &c->robust_loss, {"huber", "cauchy", "none"});
  n.GetDouble("loss_scale_m", &c->loss_scale_m, 1e-4, 10);
  n.GetDouble("prior_weight", &c->prior_weight, 0, 1e6);
  n.GetDouble("twist_prior_weight", &c->twist_prior_weight, 0, 1e6);
  n.GetInt("max_iterations", &c->max_iterations, 1, 10000);
  n.GetInt("min_keypoints", &c->min_keypoints, 3, 1000);
  n.GetDouble("max_rms_error_m", &c->max_rms_error_m, 1e-4, 100);
  n.GetDouble("outlier_m", &c->outlier_m, 0, 100);
  n.CheckKnown();
}

void ReadFilter(ConfigNode n, FilterConfig* c) {
  n.GetChoice("kind", &c->kind, {"model", "one_euro", "butterworth", "savgol", "gaussian", "none"});
  n.GetPath("model", &c->model, true);
  n.GetInt("lookahead", &c->lookahead, 0, 63);
  double lookahead_ms;
  if (n.GetDouble("lookahead_ms", &lookahead_ms, 0, 2000)) c->lookahead_ms = lookahead_ms;
  n.GetInt("window", &c->window, 1, 256);
  n.GetBool("allow_fps_mismatch", &c->allow_fps_mismatch);
  n.GetBool("anchor_centroid", &c->anchor_centroid);
  n.GetDouble("noise_gate_low_px", &c->noise_gate_low_px, 0, 1000);
  const bool high = n.GetDouble("noise_gate_high_px", &c->noise_gate_high_px, 0, 1000);
  // One high end given is the high end at every lookahead (as before the two were told apart,
  // sessions recorded then included).
  if (!n.GetDouble("noise_gate_causal_high_px", &c->noise_gate_causal_high_px, 0, 1000) && high)
    c->noise_gate_causal_high_px = c->noise_gate_high_px;
  n.GetDouble("smoothing_ms", &c->smoothing_ms, 0, 1000);
  n.GetDouble("ensemble_sigma_ms", &c->ensemble_sigma_ms, 0, 1000);
  auto optional_double = [&](const char* key, std::optional<double>* value, double min,
                             double max) {
    double v;
    if (n.GetDouble(key, &v, min, max)) *value = v;
  };
  auto optional_int = [&](const char* key, std::optional<int>* value, int min, int max) {
    int v;
    if (n.GetInt(key, &v, min, max)) *value = v;
  };
  optional_double("min_cutoff_hz", &c->min_cutoff_hz, 1e-3, 1000);
  optional_double("beta", &c->beta, 0, 1000);
  optional_double("d_cutoff_hz", &c->d_cutoff_hz, 1e-3, 1000);
  optional_int("order", &c->order, 1, 8);
  optional_double("cutoff_hz", &c->cutoff_hz, 1e-3, 1000);
  optional_int("past", &c->past, 0, 128);
  optional_int("degree", &c->degree, 0, 10);
  optional_double("sigma_frames", &c->sigma_frames, 1e-3, 100);
  n.CheckKnown();
}

void ReadPublish(ConfigNode n, PublishConfig* c) {
  n.GetString("data_endpoint", &c->data_endpoint);
  n.GetString("control_endpoint", &c->control_endpoint);
  for (const char* key : {"data_endpoint", "control_endpoint"}) {
    const std::string& e =
        std::string(key) == "data_endpoint" ? c->data_endpoint : c->control_endpoint;
    if (e.find("://") == std::string::npos)
      n.Fail(key, "'" + e + "' is not a ZeroMQ endpoint (e.g. tcp://127.0.0.1:5570)");
  }
  n.GetInt("send_hwm", &c->send_hwm, 1, 100000);
  n.GetInt("send_buffer_bytes", &c->send_buffer_bytes, 0, 1 << 30);
  n.GetDouble("heartbeat_interval_s", &c->heartbeat_interval_s, 0.05, 60);
  n.GetDouble("info_interval_s", &c->info_interval_s, 0.1, 3600);
  n.GetInt("zmtp_heartbeat_ms", &c->zmtp_heartbeat_ms, 0, 600000);
  ConfigNode curve = n.Child("curve");
  curve.GetPath("secret_key_file", &c->curve_secret_key_file, true);
  curve.CheckKnown();
  n.CheckKnown();
}

void ReadViewer(ConfigNode n, ViewerConfig* c) {
  if (n.GetString("listen", &c->listen) && !c->listen.empty()) {
    std::string host;
    int port = 0;
    if (!SplitListenAddress(c->listen, &host, &port))
      n.Fail("listen", "'" + c->listen +
                           "' is not HOST:PORT (e.g. 127.0.0.1:8080; \"\" turns the viewer off)");
  }
  n.GetBool("allow_remote", &c->allow_remote);
  n.GetInt("max_clients", &c->max_clients, 1, 1024);
  n.GetDouble("max_fps", &c->max_fps, 0, 1000);
  n.GetPath("web_root", &c->web_root, true);
  n.CheckKnown();
}

void ReadRecording(ConfigNode n, RecordingConfig* c) {
  n.GetBool("enabled", &c->enabled);
  n.GetPath("dir", &c->dir, false);
  if (n.GetString("prefix", &c->prefix) &&
      (c->prefix.empty() || c->prefix.find('/') != std::string::npos))
    n.Fail("prefix", "must be a non-empty file name prefix without '/'");
  n.GetDouble("rotate_mb", &c->rotate_mb, 0, 1e9);
  n.GetDouble("rotate_minutes", &c->rotate_minutes, 0, 1e9);
  n.GetBool("outputs", &c->outputs);
  n.CheckKnown();
}

void ReadLogging(ConfigNode n, LoggingConfig* c) {
  n.GetChoice("level", &c->level, {"trace", "debug", "info", "warn", "error", "off"});
  n.GetBool("json", &c->json);
  n.GetPath("file", &c->file, false);
  n.GetDouble("stats_interval_s", &c->stats_interval_s, 0, 3600);
  n.CheckKnown();
}

void ReadPipeline(ConfigNode n, PipelineConfig* c) {
  n.GetInt("input_queue", &c->input_queue, 1, 1000000);
  n.GetInt("output_queue", &c->output_queue, 1, 100000);
  n.GetInt("recorder_queue", &c->recorder_queue, 1, 10000000);
  n.GetInt("subject_threads", &c->subject_threads, 0, 256);
  n.CheckKnown();
}

void ReadConfig(const YAML::Node& root, const std::string& source, const std::string& dir,
                Config* config) {
  ConfigNode n(root, source, "", dir);
  ReadInput(n.Child("input"), &config->input);
  ReadSkeleton(n.Child("skeleton"), &config->skeleton);
  ReadTriangulation(n.Child("triangulation"), &config->triangulation);
  ReadTracking(n.Child("tracking"), &config->tracking);
  ReadIk(n.Child("ik"), &config->ik);
  ReadFilter(n.Child("filter"), &config->filter);
  ReadPublish(n.Child("publish"), &config->publish);
  ReadViewer(n.Child("viewer"), &config->viewer);
  ReadRecording(n.Child("recording"), &config->recording);
  ReadLogging(n.Child("logging"), &config->logging);
  ReadPipeline(n.Child("pipeline"), &config->pipeline);
  n.CheckKnown();
}

YAML::Node LoadYaml(const std::string& text, const std::string& source) {
  try {
    return YAML::Load(text);
  } catch (const YAML::Exception& e) {
    throw InputError(source, e.mark.line + 1, "YAML syntax: " + e.msg);
  }
}

// What a config file overrides: the embedded default's choices, with paths into the bundled
// data (not checked here: a config that replaces them must not fail on their account).
Config BaseConfig() {
  Config config;
  const std::string data = BundledDataDir();
  config.input.synthetic.clip = data + "/clips/walk_normal.bvh";
  config.input.synthetic.distractor_clip = data + "/clips/wave_both_hands.bvh";
  config.skeleton.bvh = data + "/clips/walk_normal.bvh";
  config.skeleton.keypoint_map = data + "/keypoint_maps/bandai_namco_halpe26.yaml";
  // The filter that measures best on the chain's own output (README, *The whole pipeline*):
  // the bundled model at a lookahead of 4 frames; a config that names a classical filter
  // leaves the model path unused.
  config.filter.kind = "model";
  config.filter.model = BundledModelsDir() + "/default.pt";
  config.filter.lookahead = 4;
  return config;
}

}  // namespace

const char* SourceKindName(SourceKind kind) {
  switch (kind) {
    case SourceKind::kSynthetic:
      return "synthetic";
    case SourceKind::kZmq:
      return "zmq";
    case SourceKind::kReplay:
      return "replay";
    case SourceKind::kOpenPose:
      return "openpose";
    case SourceKind::kBvh:
      return "bvh";
  }
  return "?";
}

const std::string& DefaultConfigYaml() {
  static const std::string yaml = kDefaultYaml;
  return yaml;
}

Config ParseConfig(const std::string& yaml_text, const std::string& source,
                   const std::string& dir) {
  Config config = BaseConfig();
  config.source = source;
  const YAML::Node root = LoadYaml(yaml_text, source);
  if (root.IsDefined() && !root.IsNull()) ReadConfig(root, source, dir, &config);
  CheckConfig(config);
  return config;
}

Config LoadConfig(const std::string& path) {
  const std::string text = ReadFileText(path);
  const std::string dir = std::filesystem::path(path).parent_path().string();
  return ParseConfig(text, path, dir);
}

Config DefaultConfig() { return ParseConfig(kDefaultYaml, "<embedded default>", BundledDataDir()); }

std::string ProcessingConfigYaml(const Config& c) {
  YAML::Emitter out;
  out.SetDoublePrecision(17);
  out << YAML::BeginMap;
  out << YAML::Key << "input" << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "layout" << YAML::Value << c.input.layout;
  out << YAML::Key << "assembly" << YAML::Value << c.input.assembly;
  out << YAML::Key << "assembly_timeout_frames" << YAML::Value << c.input.assembly_timeout_frames;
  out << YAML::Key << "assembly_adaptive_timeout" << YAML::Value
      << c.input.assembly_adaptive_timeout;
  out << YAML::Key << "assembly_min_timeout_ms" << YAML::Value << c.input.assembly_min_timeout_ms;
  out << YAML::Key << "assembly_max_pending" << YAML::Value << c.input.assembly_max_pending;
  out << YAML::EndMap;
  out << YAML::Key << "skeleton" << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "subject" << YAML::Value << c.skeleton.subject;
  out << YAML::Key << "world_up" << YAML::Value << c.skeleton.world_up;
  if (!c.skeleton.units.empty()) out << YAML::Key << "units" << YAML::Value << c.skeleton.units;
  if (!c.skeleton.humanoid_bones.empty()) {
    out << YAML::Key << "humanoid_bones" << YAML::Value << YAML::BeginMap;
    for (const auto& [joint, bone] : c.skeleton.humanoid_bones)
      out << YAML::Key << joint << YAML::Value << bone;
    out << YAML::EndMap;
  }
  out << YAML::EndMap;
  out << YAML::Key << "triangulation" << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "min_confidence" << YAML::Value << c.triangulation.min_confidence;
  out << YAML::Key << "max_reprojection_error_px" << YAML::Value
      << c.triangulation.max_reprojection_error_px;
  out << YAML::Key << "min_views" << YAML::Value << c.triangulation.min_views;
  out << YAML::EndMap;
  if (c.tracking.max_subjects > 1) {  // sessions of one person stay as they were
    const TrackingConfig& t = c.tracking;
    out << YAML::Key << "tracking" << YAML::Value << YAML::BeginMap;
    out << YAML::Key << "max_subjects" << YAML::Value << t.max_subjects;
    out << YAML::Key << "name_prefix" << YAML::Value << t.name_prefix;
    out << YAML::Key << "confirm_frames" << YAML::Value << t.confirm_frames;
    out << YAML::Key << "confirm_views" << YAML::Value << t.confirm_views;
    out << YAML::Key << "tentative_max_misses" << YAML::Value << t.tentative_max_misses;
    out << YAML::Key << "drop_frames" << YAML::Value << t.drop_frames;
    out << YAML::Key << "reacquire_s" << YAML::Value << t.reacquire_s;
    out << YAML::Key << "reacquire_radius_m" << YAML::Value << t.reacquire_radius_m;
    out << YAML::Key << "min_views" << YAML::Value << t.min_views;
    out << YAML::Key << "min_keypoints" << YAML::Value << t.min_keypoints;
    out << YAML::Key << "gate_m" << YAML::Value << t.gate_m;
    out << YAML::Key << "gate_growth_m" << YAML::Value << t.gate_growth_m;
    out << YAML::Key << "pair_gate_m" << YAML::Value << t.pair_gate_m;
    out << YAML::Key << "duplicate_radius_m" << YAML::Value << t.duplicate_radius_m;
    out << YAML::Key << "empty_view_share" << YAML::Value << t.empty_view_share;
    out << YAML::Key << "fit_bones" << YAML::Value << t.fit_bones;
    out << YAML::EndMap;
  }
  out << YAML::Key << "ik" << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "robust_loss" << YAML::Value << c.ik.robust_loss;
  out << YAML::Key << "loss_scale_m" << YAML::Value << c.ik.loss_scale_m;
  out << YAML::Key << "prior_weight" << YAML::Value << c.ik.prior_weight;
  out << YAML::Key << "twist_prior_weight" << YAML::Value << c.ik.twist_prior_weight;
  out << YAML::Key << "max_iterations" << YAML::Value << c.ik.max_iterations;
  out << YAML::Key << "min_keypoints" << YAML::Value << c.ik.min_keypoints;
  out << YAML::Key << "max_rms_error_m" << YAML::Value << c.ik.max_rms_error_m;
  out << YAML::Key << "outlier_m" << YAML::Value << c.ik.outlier_m;
  out << YAML::EndMap;
  out << YAML::Key << "filter" << YAML::Value << YAML::BeginMap;
  out << YAML::Key << "kind" << YAML::Value << c.filter.kind;
  if (!c.filter.model.empty()) out << YAML::Key << "model" << YAML::Value << c.filter.model;
  out << YAML::Key << "lookahead" << YAML::Value << c.filter.lookahead;
  if (c.filter.lookahead_ms)
    out << YAML::Key << "lookahead_ms" << YAML::Value << *c.filter.lookahead_ms;
  out << YAML::Key << "window" << YAML::Value << c.filter.window;
  out << YAML::Key << "allow_fps_mismatch" << YAML::Value << c.filter.allow_fps_mismatch;
  out << YAML::Key << "anchor_centroid" << YAML::Value << c.filter.anchor_centroid;
  out << YAML::Key << "noise_gate_low_px" << YAML::Value << c.filter.noise_gate_low_px;
  out << YAML::Key << "noise_gate_high_px" << YAML::Value << c.filter.noise_gate_high_px;
  out << YAML::Key << "noise_gate_causal_high_px" << YAML::Value
      << c.filter.noise_gate_causal_high_px;
  out << YAML::Key << "smoothing_ms" << YAML::Value << c.filter.smoothing_ms;
  out << YAML::Key << "ensemble_sigma_ms" << YAML::Value << c.filter.ensemble_sigma_ms;
  auto optional = [&](const char* key, const auto& value) {
    if (value) out << YAML::Key << key << YAML::Value << *value;
  };
  optional("min_cutoff_hz", c.filter.min_cutoff_hz);
  optional("beta", c.filter.beta);
  optional("d_cutoff_hz", c.filter.d_cutoff_hz);
  optional("order", c.filter.order);
  optional("cutoff_hz", c.filter.cutoff_hz);
  optional("past", c.filter.past);
  optional("degree", c.filter.degree);
  optional("sigma_frames", c.filter.sigma_frames);
  out << YAML::EndMap;
  out << YAML::EndMap;
  return std::string(out.c_str()) + "\n";
}

void ApplyProcessingConfig(const std::string& yaml, const std::string& source, Config* config) {
  Config recorded = BaseConfig();
  recorded.source = source;
  // Sessions recorded before the adaptive assembly wait have no such key: they waited the
  // whole timeout, and replay must too.
  recorded.input.assembly_adaptive_timeout = false;
  // Nor had those before the centroid-anchored root: their filter smoothed the hips' own
  // translation.
  recorded.filter.anchor_centroid = false;
  // Nor those before the model's noise gate: its output went out whatever the noise.
  recorded.filter.noise_gate_low_px = recorded.filter.noise_gate_high_px = 0;
  recorded.filter.noise_gate_causal_high_px = 0;
  // Nor those before the model's smoothing: its output went out as the network gave it.
  recorded.filter.smoothing_ms = 0;
  // Nor those before the blend of neighbouring frames.
  recorded.filter.ensemble_sigma_ms = 0;
  // Nor those before the IK dropped outliers: a solve above max_rms_error_m failed.
  recorded.ik.outlier_m = 0;
  ReadConfig(LoadYaml(yaml, source), source, "", &recorded);
  config->input.layout = recorded.input.layout;
  config->input.assembly = recorded.input.assembly;
  config->input.assembly_timeout_frames = recorded.input.assembly_timeout_frames;
  config->input.assembly_adaptive_timeout = recorded.input.assembly_adaptive_timeout;
  config->input.assembly_min_timeout_ms = recorded.input.assembly_min_timeout_ms;
  config->input.assembly_max_pending = recorded.input.assembly_max_pending;
  config->skeleton.subject = recorded.skeleton.subject;
  config->skeleton.world_up = recorded.skeleton.world_up;
  config->skeleton.units = recorded.skeleton.units;
  config->skeleton.humanoid_bones = recorded.skeleton.humanoid_bones;
  config->triangulation = recorded.triangulation;
  config->tracking = recorded.tracking;
  config->ik = recorded.ik;
  config->filter = recorded.filter;
}

bool IsLocalEndpoint(const std::string& endpoint) {
  if (endpoint.rfind("ipc://", 0) == 0 || endpoint.rfind("inproc://", 0) == 0) return true;
  if (endpoint.rfind("tcp://", 0) != 0) return false;  // pgm, udp, ws...: reachable
  std::string host = endpoint.substr(6);
  // tcp://[::1]:5570, tcp://127.0.0.1:5570, tcp://localhost:*; a ';' source part is not ours.
  if (!host.empty() && host[0] == '[') {
    const size_t close = host.find(']');
    return close != std::string::npos && host.substr(1, close - 1) == "::1";
  }
  const size_t colon = host.rfind(':');
  if (colon != std::string::npos) host = host.substr(0, colon);
  if (host == "localhost" || host == "lo") return true;
  return host.rfind("127.", 0) == 0;
}

bool SplitListenAddress(const std::string& listen, std::string* host, int* port) {
  const size_t colon = listen.rfind(':');
  if (colon == std::string::npos || colon == 0 || colon + 1 == listen.size()) return false;
  std::string h = listen.substr(0, colon);
  if (h.front() == '[') {
    if (h.size() < 3 || h.back() != ']') return false;
    h = h.substr(1, h.size() - 2);
  } else if (h.find(':') != std::string::npos) {
    return false;  // an IPv6 address needs brackets
  }
  const std::string digits = listen.substr(colon + 1);
  if (digits.size() > 5 || digits.find_first_not_of("0123456789") != std::string::npos)
    return false;
  const int p = std::stoi(digits);
  if (p > 65535) return false;
  *host = h;
  *port = p;
  return true;
}

bool IsLoopbackHost(const std::string& host) {
  return host == "localhost" || host == "::1" || host.rfind("127.", 0) == 0;
}

void CheckConfig(const Config& c) {
  const std::string& src = c.source;
  auto fail = [&](const std::string& field, const std::string& message) {
    throw InputError(src, "field '" + field + "': " + message);
  };
  switch (c.input.source) {
    case SourceKind::kSynthetic:
      if (c.input.synthetic.clip.empty()) fail("input.synthetic.clip", "required");
      break;
    case SourceKind::kZmq:
      if (c.input.zmq.cameras.empty())
        fail("input.zmq.cameras", "at least one camera {name, endpoint} is required");
      if (c.input.calibration.empty()) fail("input.calibration", "required with input.source: zmq");
      for (size_t i = 0; i < c.input.zmq.cameras.size(); ++i)
        for (size_t j = 0; j < i; ++j)
          if (c.input.zmq.cameras[i].name == c.input.zmq.cameras[j].name)
            fail("input.zmq.cameras[" + std::to_string(i) + "].name",
                 "camera '" + c.input.zmq.cameras[i].name + "' is listed twice");
      if (!(c.input.fps > 0))
        fail("input.fps", "required with input.source: zmq (the cameras' frame rate)");
      break;
    case SourceKind::kReplay:
      if (c.input.replay.files.empty())
        fail("input.replay.files", "at least one session file is required");
      break;
    case SourceKind::kOpenPose:
      if (c.input.openpose.dir.empty())
        fail("input.openpose.dir", "required with input.source: openpose");
      if (c.input.calibration.empty())
        fail("input.calibration", "required with input.source: openpose");
      break;
    case SourceKind::kBvh:
      if (c.input.bvh.clip.empty()) fail("input.bvh.clip", "required with input.source: bvh");
      break;
  }
  if (c.skeleton.bvh.empty() && c.input.source != SourceKind::kBvh &&
      c.input.source != SourceKind::kReplay)
    fail("skeleton.bvh", "required");
  if (c.skeleton.keypoint_map.empty() && c.input.source != SourceKind::kBvh &&
      c.input.source != SourceKind::kReplay)
    fail("skeleton.keypoint_map", "required");
  if (c.tracking.max_subjects > 1) {
    if (c.input.source == SourceKind::kBvh)
      fail("tracking.max_subjects", "needs camera input: input.source bvh has one subject");
    if (c.tracking.name_prefix.empty() ||
        c.tracking.name_prefix.find_first_not_of(
            "abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789_-.") !=
            std::string::npos)
      fail("tracking.name_prefix", "'" + c.tracking.name_prefix +
                                       "' must be letters, digits, '_', '-' or '.'");
    try {
      c.tracking.Check();
    } catch (const InputError& e) {
      fail("tracking", e.what());
    }
  }
  if (c.filter.kind == "model" && c.filter.model.empty())
    fail("filter.model", "required with filter.kind: model");
  if (!c.filter.NoiseGateValid()) {
    std::ostringstream low;
    low << c.filter.noise_gate_low_px;
    FilterConfig causal_alone = c.filter;
    causal_alone.noise_gate_causal_high_px = c.filter.noise_gate_high_px;
    fail(causal_alone.NoiseGateValid() ? "filter.noise_gate_causal_high_px"
                                       : "filter.noise_gate_high_px",
         "must be above filter.noise_gate_low_px (" + low.str() + " px), or both 0 (no gate)");
  }
  if (c.publish.data_endpoint == c.publish.control_endpoint &&
      c.publish.data_endpoint.find('*') == std::string::npos)
    fail("publish.control_endpoint", "must differ from publish.data_endpoint");
  const bool exposed =
      !IsLocalEndpoint(c.publish.data_endpoint) || !IsLocalEndpoint(c.publish.control_endpoint);
  if (exposed && c.publish.curve_secret_key_file.empty())
    fail("publish.curve.secret_key_file",
         "required when binding beyond loopback (" +
             (!IsLocalEndpoint(c.publish.data_endpoint) ? c.publish.data_endpoint
                                                        : c.publish.control_endpoint) +
             "); make one with `mocap keygen FILE`");
  if (!c.viewer.listen.empty()) {
    std::string host;
    int port = 0;
    if (!SplitListenAddress(c.viewer.listen, &host, &port))
      fail("viewer.listen", "'" + c.viewer.listen + "' is not HOST:PORT (e.g. 127.0.0.1:8080)");
    if (!IsLoopbackHost(host) && !c.viewer.allow_remote)
      fail("viewer.allow_remote",
           "required to serve the viewer beyond loopback (" + c.viewer.listen +
               "): the page and its WebSocket have no authentication or encryption");
  }
}

}  // namespace mocap
