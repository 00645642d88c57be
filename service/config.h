// mocapd's configuration: a plain struct read from YAML (every field optional; the defaults
// are the embedded default), validated once at start so the pipeline can trust it.
//
// Errors name the file, line and field ("mocapd.yaml:12: field 'publish.send_hwm':
// expected an integer, got 'lots'"); an unknown key, a wrong type, a value out of range or
// a missing file are all refused. Relative paths are relative to the config file's folder;
// ${MOCAP_DATA} and ${MOCAP_MODELS} name the bundled data and models, ${VAR} the environment.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "capture/people_tracker.h"

#include "capture/synth_noise.h"

namespace mocap {

enum class SourceKind { kSynthetic, kZmq, kReplay, kOpenPose, kBvh };
const char* SourceKindName(SourceKind kind);

// The synthetic rig: BVH clips played through FK -> keypoints -> N cameras on a ring -> the
// noise real detectors make (capture/synthetic_rig.h documents each process). The defaults
// are the rig's.
struct SyntheticInputConfig {
  std::string clip;             // the subject's motion
  std::string distractor_clip;  // second person, source of mis-association spikes ("": none)
  bool loop = true;
  bool realtime = true;  // paced at the clip's rate; false: as fast as the pipeline takes them
  double speed = 1.0;    // realtime playback speed factor
  int cameras = 8;
  uint64_t seed = 1;
  // The detector model: realistic (errors scaled to the person's image height, drifting,
  // per-camera offsets, gross errors, self-occlusion) or white (Gaussian noise_px).
  SynthDetector detector = SynthDetector::kRealistic;
  double noise_scale = 1.0;  // multiplies every error of either model
  // The realistic model's parameters (input.synthetic.realistic; the other processes come
  // from the fields here).
  SynthNoiseConfig realistic = SynthNoiseConfig::Realistic();
  double noise_px = 1.0;            // white: 2D Gaussian noise, pixels (at the reference depth)
  double dropout = kRealisticDropoutProb;         // a keypoint goes undetected, per view
  double swap_probability = kRealisticSwapProb;  // a left/right swap starts in a view, per frame
  double spike_rate = 0.02;    // a mis-association spike starts, per frame (needs a distractor)
  double camera_drop = 0.005;  // probability a camera frame is lost
  double latency_ms = 8.0;     // detector latency
  double jitter_ms = 3.0;      // arrival jitter (standard deviation)
  int64_t max_frames = 0;      // stop after this many frames (0: no limit)
  // Several people (with tracking.max_subjects > 1): more performers after `clip`, each with
  // a body scale, placed apart with crossing paths (capture/synthetic_rig.h), and ghost
  // detections per view and frame.
  struct Performer {
    std::string clip;
    double body_scale = 1.0;
  };
  std::vector<Performer> performers;
  double ghost_rate = 0.0;
};

struct ZmqCameraInput {
  std::string name;      // camera name in the calibration file
  std::string endpoint;  // detector's PUB endpoint (connected); topic kp2d/<name>
};

// 2D detectors publishing Keypoints2D over ZeroMQ.
struct ZmqInputConfig {
  std::vector<ZmqCameraInput> cameras;
  int64_t max_message_bytes = 1 << 20;  // larger messages are counted as oversized and dropped
  int receive_hwm = 1000;
};

// A recorded session file (or several rotated ones, in order) streamed back.
struct ReplayInputConfig {
  std::vector<std::string> files;
  bool fast = false;   // as fast as the pipeline takes them, nothing dropped
  double speed = 1.0;  // otherwise paced at the recorded arrival times / speed
  bool loop = false;
};

// OpenPose JSON: one folder per camera (<dir>/<camera>_json or <dir>/<camera>).
struct OpenPoseInputConfig {
  std::string dir;
  double fps = 30.0;
  bool realtime = true;
};

// A BVH clip published as-is (no cameras, triangulation or IK): for client development.
struct BvhInputConfig {
  std::string clip;
  bool loop = true;
  double speed = 1.0;
  bool realtime = true;
};

struct InputConfig {
  SourceKind source = SourceKind::kSynthetic;
  std::string calibration;          // rig calibration (zmq, openpose); synthetic makes its own
  std::string layout = "HALPE_26";  // the detectors' keypoint layout
  std::string assembly = "frame_number";  // group cameras by frame_number or timestamp
  double assembly_timeout_frames = 1.5;   // wait for late cameras at most, in frame periods
  bool assembly_adaptive_timeout = true;  // wait only as long as the cameras' recent spread needs
  double assembly_min_timeout_ms = 1.0;   // the shortest adaptive wait
  int assembly_max_pending = 16;          // camera sets waiting at most
  double fps = 0;  // nominal rig rate; 0: from the source (clip, session, openpose.fps;
                   // zmq: required; synthetic and bvh: only their own rate, clip x speed)
  SyntheticInputConfig synthetic;
  ZmqInputConfig zmq;
  ReplayInputConfig replay;
  OpenPoseInputConfig openpose;
  BvhInputConfig bvh;
};

struct SkeletonConfig {
  std::string bvh;           // skeleton definition (its first frame is not used)
  std::string keypoint_map;  // detector keypoints -> joints
  std::string subject = "actor";
  std::string world_up = "y";  // the calibration world's up axis: y or z (the wire is Y up)
  std::string units;  // the skeleton's length unit: m, cm or mm ("": the keypoint map's, else cm)
  std::vector<std::pair<std::string, std::string>> humanoid_bones;  // joint -> Unity bone overrides
};

struct TriangulationConfig {
  double min_confidence = 0.3;              // views below this confidence are ignored
  double max_reprojection_error_px = 15.0;  // outlier views dropped above this
  int min_views = 2;
};

// Several people in the volume (capture/people_tracker.h): max_subjects > 1 turns the
// association and tracking on, each subject named name_prefix + its id (subject_1, ...). The
// default, 1, is the single-person pipeline (skeleton.subject names its one subject).
struct TrackingConfig : PeopleTrackerConfig {
  TrackingConfig() { max_subjects = 1; }
  std::string name_prefix = "subject_";
  // Bone lengths fitted to each subject from its first seconds of full solves (a child and an
  // adult in one volume): its SkeletonDef gets a new revision with them.
  bool fit_bones = true;
};

struct IkConfig {
  std::string robust_loss = "huber";  // huber, cauchy or none
  double loss_scale_m = 0.03;         // where the robust kernel turns from quadratic
  double prior_weight = 0.01;         // pull toward the previous frame (m^2 per rad^2)
  double twist_prior_weight = 1e-3;   // pull of free bone twists toward the rest pose
  int max_iterations = 20;
  int min_keypoints = 6;
  double max_rms_error_m = 0.10;  // a solve ending above this is a failure
  // ...unless it succeeds without the few keypoints farther than this from it, a limb
  // triangulated onto someone else (IkOptions::outlier_m). 0: off.
  double outlier_m = 0.15;
};

struct FilterConfig {
  // model (the denoising network), or a classical filter on the rotations: one_euro,
  // butterworth, savgol, gaussian, none. The root channels get a filter of their own (One Euro,
  // or the rotation filter's kind with a lookahead: pose_filter.cc).
  std::string kind = "one_euro";
  std::string model;                // kind: model
  int lookahead = 0;                // frames the filter may wait for (output delay)
  // The same as a time: when set, the lookahead is round(lookahead_ms x fps / 1000) frames of
  // the stream (133.3 ms: 4 frames at 30 fps, 16 at 120), so one setting serves every rate.
  std::optional<double> lookahead_ms;
  int window = 16;                  // classical filters: frames of history
  // Run a model on a stream below half its rate (StreamingDenoiser cannot read it there), a
  // frame per window sample.
  bool allow_fps_mismatch = false;
  // The root filter smooths the body's centroid and the root is placed to keep the filtered
  // pose on it (StreamingConfig::anchor_centroid); false: it smooths the hips' translation.
  bool anchor_centroid = true;
  // kind model: the network's output is blended with its input by how noisy the subject's
  // capture is (the triangulation's mean reprojection error, averaged over the last second):
  // at or below noise_gate_low_px the input passes unchanged (a clean capture is left alone),
  // at or above the high end the network's output goes out, in between a linear share. The high
  // end is noise_gate_high_px with a lookahead (and offline), noise_gate_causal_high_px at
  // lookahead 0, where the network extrapolates and is worth less: a share below 1 lets the
  // input's frame-to-frame noise through, so the gate opens as early as the network earns it
  // (docs/denoiser.md, *What the gate costs in steadiness*). Pixels as 8 views would leave
  // them (GateNoisePx, pose_filter.h). A high end of 0 (with a low end of 0): off.
  double noise_gate_low_px = 2.5, noise_gate_high_px = 3.5, noise_gate_causal_high_px = 5.0;
  // kind model: the network's output through the chain-tuned Butterworth with smoothing_ms of
  // lookahead (SmoothingFilter, pose_filter.h; each joint's rotation filtered as a rotation),
  // before the noise gate. Its lookahead is taken from the filter's where that is at least four
  // times as long (SmoothingFrames: 67 ms from 267 ms of lookahead, 8 frames at 30 fps), so the
  // delay stays the lookahead; none at shorter lookaheads. It steadies the motion for a little
  // position error (docs/denoiser.md, *Smoothing the network's output*). 0: none.
  double smoothing_ms = 67;
  // kind model, where the smoothing above is off (shorter lookaheads): each frame the network
  // gives is blended with its neighbours' inside the lookahead, a Gaussian of
  // ensemble_sigma_ms in time out to two sigmas (StreamingConfig::ensemble_sigma_ms): steadier
  // output at no more delay (docs/denoiser.md, *Blending neighbouring frames*). 0: none.
  double ensemble_sigma_ms = 20;
  // The gate's high end at `lookahead` frames.
  double NoiseGateHighPx(int lookahead) const {
    return lookahead > 0 ? noise_gate_high_px : noise_gate_causal_high_px;
  }
  // The gate's ends make sense: 0 <= low < high, or both 0, for each high end.
  bool NoiseGateValid() const {
    auto valid = [&](double high) {
      return high > noise_gate_low_px || (high == 0 && noise_gate_low_px == 0);
    };
    return noise_gate_low_px >= 0 && valid(noise_gate_high_px) && valid(noise_gate_causal_high_px);
  }
  // Classical filter parameters; unset: the tuned values shipped with the models (per filter
  // and lookahead in time; those in frames scaled from the tuned rate to the stream's: a
  // Gaussian of 1 frame at 30 fps is one of 4 at 120), else the filters' defaults. Those given
  // here are frames of the stream.
  std::optional<double> min_cutoff_hz, beta, d_cutoff_hz;  // one_euro
  std::optional<int> order;                                // butterworth
  std::optional<double> cutoff_hz;                         // butterworth
  std::optional<int> past, degree;                         // savgol (past also gaussian)
  std::optional<double> sigma_frames;                      // gaussian
};

struct PublishConfig {
  std::string data_endpoint = "tcp://127.0.0.1:5570";     // PUB
  std::string control_endpoint = "tcp://127.0.0.1:5571";  // ROUTER
  int send_hwm = 8;               // messages queued per subscriber before it drops
  int send_buffer_bytes = 65536;  // kernel send buffer per connection (0: system default)
  double heartbeat_interval_s = 1.0;
  double info_interval_s = 2.0;       // ServerInfo and skeletons re-published this often
  int zmtp_heartbeat_ms = 1000;       // ZMTP PING interval; peers silent 3x this are dropped
  std::string curve_secret_key_file;  // required when binding beyond loopback
};

// The live 3D viewer: a web page and its frames (JSON over a WebSocket) served from one port.
struct ViewerConfig {
  std::string listen = "127.0.0.1:8080";  // HOST:PORT ("": no viewer; port 0: the system picks)
  bool allow_remote = false;              // required to listen beyond loopback (no auth, no TLS)
  int max_clients = 8;                    // WebSocket clients at once; more are refused
  // Frames per second sent to each client at most (0: every frame). A browser draws at its
  // display's rate: a 120 fps stream sent whole costs the daemon twice the encoding for frames
  // nobody sees.
  double max_fps = 60;
  std::string web_root;                   // the page's files ("": the bundled ones)
};

struct RecordingConfig {
  bool enabled = false;  // record from start
  std::string dir = "recordings";
  std::string prefix = "mocapd";
  double rotate_mb = 1024;     // start a new file after this many MB (0: never)
  double rotate_minutes = 60;  // or after this long (0: never)
  bool outputs = true;         // also record output frames (needed to verify a replay)
};

struct LoggingConfig {
  std::string level = "info";     // trace, debug, info, warn, error, off
  bool json = false;              // JSON lines instead of text
  std::string file;               // also append to this file
  double stats_interval_s = 5.0;  // stats line period (0: off)
};

struct PipelineConfig {
  int input_queue = 256;      // camera frames waiting for the processing thread
  int output_queue = 16;      // frames waiting for the publisher
  int recorder_queue = 4096;  // records waiting for the disk
  int subject_threads = 0;    // several people: threads for the subjects' IK (0: one per core)
};

struct Config {
  std::string source = "<embedded default>";  // where it was read from, for messages
  InputConfig input;
  SkeletonConfig skeleton;
  TriangulationConfig triangulation;
  TrackingConfig tracking;
  IkConfig ik;
  FilterConfig filter;
  PublishConfig publish;
  ViewerConfig viewer;
  RecordingConfig recording;
  LoggingConfig logging;
  PipelineConfig pipeline;
};

// Parses YAML text; `source` names it in errors, `dir` resolves relative paths. Throws
// InputError naming the field. The result has passed CheckConfig.
Config ParseConfig(const std::string& yaml_text, const std::string& source, const std::string& dir);
Config LoadConfig(const std::string& path);
// The embedded default: the synthetic rig on the bundled walk clip, published on loopback.
Config DefaultConfig();
const std::string& DefaultConfigYaml();

// Cross-field checks (called by ParseConfig; call again after changing a Config in code).
// Throws InputError naming the config's source and the field.
void CheckConfig(const Config& config);

// The settings that decide what the processing stages compute (input.layout and assembly,
// skeleton.subject / world_up / units / humanoid_bones, triangulation, tracking, ik, filter) as
// YAML, and
// back: a recording stores them so its replay computes exactly what the recording daemon did.
// Doubles are written with 17 significant digits (exact round trip).
std::string ProcessingConfigYaml(const Config& config);
// Overrides those settings of *config from `yaml`; throws InputError (source `source`).
void ApplyProcessingConfig(const std::string& yaml, const std::string& source, Config* config);

// True for endpoints that cannot be reached from another host: tcp on 127.0.0.0/8, ::1 or
// localhost, and ipc:// and inproc://.
bool IsLocalEndpoint(const std::string& endpoint);

// viewer.listen split into host and port: "127.0.0.1:8080", "localhost:0", "[::1]:8080",
// "0.0.0.0:8080". False when it is not HOST:PORT with a port in 0..65535.
bool SplitListenAddress(const std::string& listen, std::string* host, int* port);
// True for a viewer host that cannot be reached from another machine (127.0.0.0/8, ::1,
// localhost).
bool IsLoopbackHost(const std::string& host);

}  // namespace mocap
