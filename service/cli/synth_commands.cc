// mocap synth: a synthetic capture rig (capture/synthetic_rig.h) as a command.
#include <algorithm>
#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <optional>
#include <queue>
#include <thread>
#include <zmq.hpp>

#include "capture/calibration.h"
#include "capture/openpose_json.h"
#include "capture/session.h"
#include "capture/synthetic_rig.h"
#include "ik/bvh.h"
#include "ik/input_error.h"
#include "service/cli/commands.h"
#include "service/data_paths.h"
#include "service/sources/kp2d_zmq.h"
#include "session.pb.h"

namespace mocap::cli {
namespace {

namespace fs = std::filesystem;

std::atomic<bool> g_stop{false};  // set by SIGINT / SIGTERM

// The clips performers cycle through with --subjects N and no --bvh.
const char* const kDefaultPeopleClips[] = {"clips/walk_normal.bvh", "clips/wave_both_hands.bvh"};
constexpr double kDefaultPeopleGhostRate = 0.02;

struct SynthArgs {
  std::vector<std::string> bvh;  // empty: the bundled walk (several subjects: walk and wave)
  int subjects = 1;
  std::optional<double> ghost_rate;  // unset: kDefaultPeopleGhostRate with several subjects
  std::vector<double> body_scales;   // unset: 1 (one subject), kDefaultBodyScales (several)
  std::string distractor;  // empty: the subject's clip, half a clip ahead (one subject only)
  bool no_distractor = false;
  std::string keypoint_map = BundledDataDir() + "/" + kDefaultSynthKeypointMap;
  int cameras = 8;
  double radius_m = 0.0;
  std::string calibration;  // a calibrated rig's cameras instead of the ring
  bool ring_given = false;  // --cameras or --radius
  uint64_t seed = 1;
  int64_t frames = 0;
  bool loop = false;
  bool clean = false;
  std::string detector = "realistic";
  SynthNoiseConfig noise = SynthNoiseConfig::Realistic();
  std::string rig_out, json_out, session_out, zmq_endpoint;
  bool fast = false;
};

// Views of several frames in the order they arrive (a view of frame N can arrive after one
// of frame N + 1 when the jitter is large).
struct Arrival {
  int64_t arrival_ns;
  int64_t frame;
  int camera;
  CameraFrame2D view;
  std::vector<int> who;  // per person in the view: the performer, -1 nobody
  bool operator>(const Arrival& o) const {
    return std::tie(arrival_ns, frame, camera) > std::tie(o.arrival_ns, o.frame, o.camera);
  }
};
using ArrivalQueue = std::priority_queue<Arrival, std::vector<Arrival>, std::greater<Arrival>>;

class Outputs {
 public:
  Outputs(const SynthArgs& args, const SyntheticRig& rig, zmq::context_t* context)
      : args_(args), rig_(rig) {
    const Rig& cameras = rig.rig();
    const int N = rig.num_performers();
    for (const std::string* file : {&args.rig_out, &args.session_out}) {
      const fs::path parent = fs::path(*file).parent_path();
      if (!file->empty() && !parent.empty()) fs::create_directories(parent);
    }
    if (!args.rig_out.empty()) WriteCalibration(args.rig_out, cameras);
    if (!args.json_out.empty()) {
      const fs::path root(args.json_out);
      fs::create_directories(root / "calibration");
      WriteCalibration((root / "calibration" / "Calib.toml").string(), cameras);
      for (const Camera& c : cameras.cameras)
        fs::create_directories(root / "pose" / (c.name + "_json"));
      // Performer 0's truth under today's names, performer i's with a _performer_<i> suffix.
      csv_.resize(N);
      truth_motion_.resize(N);
      for (int i = 0; i < N; ++i) {
        const fs::path csv = root / (TruthName(i) + "_keypoints.csv");
        csv_[i].open(csv.string());
        if (!csv_[i]) throw InputError(csv.string(), "cannot write");
        csv_[i] << "frame,time_s";
        for (const std::string& k : rig.layout().keypoints)
          csv_[i] << "," << k << "_x," << k << "_y," << k << "_z";
        csv_[i] << "\n";
        truth_motion_[i].frame_time_s = rig.frame_time_s();
        truth_motion_[i].num_channels = rig.performer_skeleton(i).num_channels();
      }
      if (N > 1) {
        // Who each OpenPose person is: people[person_index] of that camera's file.
        const fs::path who = root / "detection_truth.csv";
        detections_.open(who.string());
        if (!detections_) throw InputError(who.string(), "cannot write");
        detections_ << "frame,camera,person_index,performer\n";
      }
    }
    if (!args.session_out.empty()) {
      SessionHeader h;
      h.software_version = std::string("mocap ") + MOCAP_VERSION;
      h.creation_time_unix_ns = std::chrono::duration_cast<std::chrono::nanoseconds>(
                                    std::chrono::system_clock::now().time_since_epoch())
                                    .count();
      h.rig = cameras;
      h.keypoint_layout = rig.layout().name;
      Motion empty;
      empty.frame_time_s = rig.frame_time_s();
      empty.num_channels = rig.skeleton().num_channels();
      h.skeleton_bvh = FormatBvh(rig.skeleton(), empty);
      h.keypoint_map_yaml = ReadFileText(args.keypoint_map);
      h.frame_rate_hz = 1.0 / rig.frame_time_s();
      h.source = "mocap synth --seed " + std::to_string(args.seed);
      for (const std::string& clip : args.bvh) h.source += " " + fs::path(clip).filename().string();
      if (N > 1) h.source += " --subjects " + std::to_string(N);
      session_ = std::make_unique<SessionWriter>(args.session_out, h);
    }
    if (!args.zmq_endpoint.empty()) {
      publisher_ = std::make_unique<KeypointPublisher>(*context, args.zmq_endpoint);
      // Give subscribers that are already waiting a moment to connect (PUB drops until then).
      std::this_thread::sleep_for(std::chrono::milliseconds(300));
    }
  }

  // Publishes / writes every queued view that arrived before `before_ns`.
  void Drain(ArrivalQueue* queue, int64_t before_ns, int64_t start_ns,
             std::chrono::steady_clock::time_point t0) {
    while (!queue->empty() && queue->top().arrival_ns < before_ns && !g_stop) {
      const Arrival& a = queue->top();
      if (detections_.is_open()) {
        const std::string& camera = rig_.rig().cameras[a.camera].name;
        for (size_t d = 0; d < a.who.size(); ++d)
          detections_ << a.frame << "," << camera << "," << d << "," << a.who[d] << "\n";
      }
      if (publisher_ && !args_.fast)
        std::this_thread::sleep_until(t0 + std::chrono::nanoseconds(a.arrival_ns - start_ns));
      if (publisher_) dropped_by_socket_ += !publisher_->PublishFrame(a.view, rig_.rig());
      if (session_) session_->WriteInput(a.view);
      if (!args_.json_out.empty()) {
        const std::string& name = rig_.rig().cameras[a.camera].name;
        const fs::path path =
            fs::path(args_.json_out) / "pose" / (name + "_json") / OpenPoseFileName(name, a.frame);
        WriteOpenPoseJson(path.string(), a.view);
      }
      ++views_;
      queue->pop();
    }
  }

  void Truth(const SynthFrame& f) {
    if (session_)
      session_->WriteGroundTruth(f.frame_number, f.capture_time_ns, f.channels, f.keypoints_m);
    if (publisher_) {
      truth_.set_frame_number(f.frame_number);
      truth_.set_capture_time_ns(f.capture_time_ns);
      truth_.clear_channels();
      for (double v : f.channels) truth_.add_channels(v);
      truth_.clear_keypoints_m();
      for (const Eigen::Vector3d& k : f.keypoints_m) {
        for (int a = 0; a < 3; ++a) truth_.add_keypoints_m(k[a]);
      }
      publisher_->Publish(kTruthTopic, truth_.SerializeAsString());
    }
    for (size_t i = 0; i < csv_.size(); ++i) {
      const SynthPerson& p = f.people[i];
      std::ofstream& csv = csv_[i];
      char number[32];
      std::snprintf(number, sizeof(number), "%.6f", f.capture_time_ns * 1e-9);
      csv << f.frame_number << "," << number;
      for (const Eigen::Vector3d& k : p.keypoints_m) {
        for (int a = 0; a < 3; ++a) {
          std::snprintf(number, sizeof(number), "%.6f", k[a]);
          csv << "," << number;
        }
      }
      csv << "\n";
      Motion& m = truth_motion_[i];
      m.values.insert(m.values.end(), p.channels.begin(), p.channels.end());
      ++m.num_frames;
    }
  }

  void Finish() {
    for (size_t i = 0; i < csv_.size(); ++i) {
      csv_[i].close();
      WriteBvh((fs::path(args_.json_out) / (TruthName(static_cast<int>(i)) + ".bvh")).string(),
               rig_.performer_skeleton(static_cast<int>(i)), truth_motion_[i]);
    }
    if (detections_.is_open()) detections_.close();
    if (session_) session_->Close();
  }

  static std::string TruthName(int performer) {
    return performer == 0 ? "ground_truth" : "ground_truth_performer_" + std::to_string(performer);
  }

  int64_t views() const { return views_; }
  int64_t dropped_by_socket() const { return dropped_by_socket_; }

 private:
  const SynthArgs& args_;
  const SyntheticRig& rig_;
  std::unique_ptr<SessionWriter> session_;
  std::unique_ptr<KeypointPublisher> publisher_;
  pb::GroundTruth truth_;
  std::vector<std::ofstream> csv_;  // per performer
  std::vector<Motion> truth_motion_;
  std::ofstream detections_;
  int64_t views_ = 0;
  int64_t dropped_by_socket_ = 0;
};

constexpr double kDefaultBodyScales[] = {1.0, 0.9, 1.1, 0.8};

int Run(const SynthArgs& given) {
  SynthArgs args = given;
  if (args.subjects < 1 || args.subjects > 16)
    throw InputError("--subjects", std::to_string(args.subjects) + " is not in 1..16");
  const int N = args.subjects;
  if (args.bvh.empty()) {
    if (N == 1) {
      args.bvh.push_back(BundledDataDir() + "/" + kDefaultSynthClip);
    } else {
      for (const char* clip : kDefaultPeopleClips)
        args.bvh.push_back(BundledDataDir() + "/" + clip);
    }
  }
  const bool any_stream =
      !args.json_out.empty() || !args.session_out.empty() || !args.zmq_endpoint.empty();
  if (!any_stream && args.rig_out.empty()) {
    throw InputError("mocap synth",
                     "nothing to do: give --zmq, --json-out, --session-out and/or --rig-out");
  }
  if (args.loop && args.frames == 0 && args.zmq_endpoint.empty()) {
    throw InputError("mocap synth",
                     "--loop without --frames only makes sense with --zmq (files would never end)");
  }
  const std::optional<SynthDetector> detector = ParseSynthDetector(args.detector);
  if (!detector) throw InputError("--detector", "'" + args.detector + "' is neither white nor realistic");
  if (!(args.noise.noise_scale > 0.0) || !std::isfinite(args.noise.noise_scale))
    throw InputError("--noise-scale", "must be a finite number > 0");
  SyntheticRigConfig config;
  config.ring.num_cameras = args.cameras;
  config.ring.radius_m = args.radius_m;
  std::string calibration_up;
  if (!args.calibration.empty()) {
    if (args.ring_given)
      throw InputError("--cameras",
                       "the calibration's cameras are the rig (no --cameras or "
                       "--radius with --calibration)");
    config.cameras = ReadSyntheticRigCalibration(args.calibration, &calibration_up);
    config.ring.num_cameras = config.cameras->size();
    if (calibration_up != "+y") {
      std::printf(
          "calibration: its world is %s up; filmed turned y up, the floor the plane "
          "through its origin (the rig written and the ground truth are in that world; "
          "the views are the calibration's own)\n",
          calibration_up.c_str());
    }
  }
  config.noise = args.clean ? SynthNoiseConfig::None() : args.noise;
  if (!args.clean) config.noise.detector = *detector;
  config.noise.distractor_visible = args.noise.distractor_visible;
  config.seed = args.seed;
  config.loop = true;  // --frames decides where to stop
  // On the ZeroMQ stream capture times are on this host's monotonic clock (what a receiver
  // here stamps arrivals with); files start at 0 so one seed gives the same bytes.
  config.start_time_ns = args.zmq_endpoint.empty() ? 0 : SteadyNowNs();

  // Several subjects: ghosts and different bodies unless told otherwise.
  config.people.ghost_rate =
      args.ghost_rate ? *args.ghost_rate : (N > 1 && !args.clean ? kDefaultPeopleGhostRate : 0.0);
  config.people.body_scales = args.body_scales;
  if (config.people.body_scales.empty() && N > 1)
    config.people.body_scales.assign(std::begin(kDefaultBodyScales), std::end(kDefaultBodyScales));

  // Performer i plays clip i modulo the clips given (the rig picks distinct start frames).
  std::vector<SynthMotion> performers;
  for (int i = 0; i < N; ++i)
    performers.push_back(LoadSynthMotion(args.bvh[i % args.bvh.size()], args.keypoint_map));
  // The distractor: with one subject its own clip by default; with several only when given
  // (spikes then take limbs from the nearest performer).
  std::optional<SynthMotion> distractor;
  if (!args.no_distractor && (N == 1 || !args.distractor.empty()))
    distractor =
        LoadSynthMotion(args.distractor.empty() ? args.bvh[0] : args.distractor, args.keypoint_map);
  SyntheticRig rig(std::move(performers), std::move(distractor), config);

  const int64_t total = args.frames > 0 ? args.frames : (args.loop ? -1 : rig.clip_frames());
  // Several performers: one whose clip ends within the take plays it again from its first
  // frame, a jump back to where the clip starts (its ground truth jumps too) that a tracker
  // takes for someone new. Said, so that a subject more than performers is no surprise.
  for (int i = 0; N > 1 && i < rig.num_performers(); ++i) {
    const Motion& m = rig.performer(i).bvh.motion;
    const int64_t restart = std::llround((m.num_frames - rig.performer_start_frame(i)) *
                                         m.frame_time_s / rig.frame_time_s());
    if (total >= 0 && restart >= total) continue;
    std::printf(
        "synth: performer %d's clip restarts at frame %lld (it starts %d frames in): it "
        "jumps back to the clip's first pose there, and so does its ground truth\n",
        i, static_cast<long long>(restart), rig.performer_start_frame(i));
  }
  std::unique_ptr<zmq::context_t> context;
  if (!args.zmq_endpoint.empty()) context = std::make_unique<zmq::context_t>(1);
  Outputs outputs(args, rig, context.get());
  if (!any_stream) {
    std::printf("%s: %d cameras, ring radius %.2f m\n", args.rig_out.c_str(), rig.rig().size(),
                rig.radius_m());
    return 0;
  }

  std::signal(SIGINT, [](int) { g_stop = true; });
  std::signal(SIGTERM, [](int) { g_stop = true; });
  ArrivalQueue queue;
  SynthFrame f;
  const auto t0 = std::chrono::steady_clock::now();
  auto last_progress = t0;
  int64_t n = 0, dropped = 0, spike_frames = 0, nobody = 0;
  while ((total < 0 || n < total) && !g_stop && rig.Next(&f)) {
    // Every view of earlier frames that arrived before this frame was captured goes out first.
    outputs.Drain(&queue, f.capture_time_ns, config.start_time_ns, t0);
    for (int c = 0; c < rig.rig().size(); ++c) {
      if (!f.delivered[c]) {
        ++dropped;
        continue;
      }
      queue.push(Arrival{f.views[c].arrival_time_ns, f.frame_number, c, f.views[c],
                         f.detection_person[c]});
    }
    outputs.Truth(f);
    spike_frames += f.active_spikes > 0;
    for (int c = 0; c < rig.rig().size(); ++c) {
      if (!f.delivered[c]) continue;
      for (int who : f.detection_person[c]) nobody += who < 0;
    }
    ++n;
    const auto now = std::chrono::steady_clock::now();
    if (now - last_progress > std::chrono::seconds(2)) {
      last_progress = now;
      if (total > 0) {
        std::fprintf(stderr, "synth: frame %lld of %lld\n", static_cast<long long>(n),
                     static_cast<long long>(total));
      } else {
        std::fprintf(stderr, "synth: frame %lld\n", static_cast<long long>(n));
      }
    }
  }
  outputs.Drain(&queue, INT64_MAX, config.start_time_ns, t0);
  outputs.Finish();
  std::printf(
      "synth: %lld frames, %d cameras (ring radius %.2f m), %lld views out, %lld dropped by the "
      "rig, "
      "%lld frames with mis-association spikes, seed %llu%s\n",
      static_cast<long long>(n), rig.rig().size(), rig.radius_m(),
      static_cast<long long>(outputs.views()), static_cast<long long>(dropped),
      static_cast<long long>(spike_frames), static_cast<unsigned long long>(args.seed),
      g_stop ? " (interrupted)" : "");
  if (N > 1 || config.people.ghost_rate > 0) {
    std::printf(
        "synth: %d subjects per frame, %lld delivered detections of nobody (ghost rate %g%s)\n", N,
        static_cast<long long>(nobody), config.people.ghost_rate,
        config.noise.distractor_visible ? ", and the visible distractor" : "");
  }
  if (outputs.dropped_by_socket() > 0) {
    std::printf("synth: %lld messages dropped at the ZeroMQ high-water mark\n",
                static_cast<long long>(outputs.dropped_by_socket()));
  }
  return 0;
}

}  // namespace

void AddSynthCommands(CLI::App& app) {
  auto args = std::make_shared<SynthArgs>();
  CLI::App* synth = app.add_subcommand("synth",
                                       "Synthetic capture rig: plays a BVH clip through forward "
                                       "kinematics and a keypoint map, projects the "
                                       "keypoints into a ring of cameras (1920x1080, mild "
                                       "distortion, looking at the volume centre) and adds "
                                       "detector noise (realistic by default, "
                                       "see --detector), dropouts, left/right swaps, "
                                       "mis-association spikes (a limb taken from a distractor "
                                       "motion placed beside the subject), camera frame "
                                       "drops and arrival jitter. Deterministic for a seed. Writes "
                                       "a ZeroMQ stream (topics kp2d/<camera>, ground "
                                       "truth on synth/truth), OpenPose JSON folders laid out for "
                                       "Pose2Sim, and/or a session file; always with "
                                       "ground truth.");
  synth
      ->add_option("--bvh", args->bvh,
                   "subject motion (BVH, the shared skeleton); with --subjects N, give it several "
                   "times or as a comma list: performer i plays clip i modulo the count, each "
                   "from its own start frame (default: data/clips/walk_normal.bvh; with several "
                   "subjects walk_normal.bvh and wave_both_hands.bvh in turn)")
      ->delimiter(',');
  synth
      ->add_option("--subjects", args->subjects,
                   "performers in the volume (1..16): placed apart on a ring (1.6 m between "
                   "neighbours), every second walker turned so that paths cross, never closer "
                   "than 0.6 m; bodies scaled 1, 0.9, 1.1, 0.8 in turn (see --body-scales); "
                   "people hide each other, detections shuffled per view, detector ids 0. "
                   "Ground truth: performer 0 on the stream and in sessions; every performer "
                   "with --json-out (ground_truth_performer_<i>.*, detection_truth.csv)")
      ->capture_default_str();
  synth->add_option("--ghost-rate", args->ghost_rate,
                    "probability per view and frame of a ghost detection (a person-shaped "
                    "detection of nobody, in one view only; default 0.02 with several subjects "
                    "unless --clean, else 0)");
  synth
      ->add_option("--body-scales", args->body_scales,
                   "body scale per performer, cycled (comma list, each in 0.3..3)")
      ->delimiter(',');
  synth->add_option("--distractor", args->distractor,
                    "distractor motion for mis-association spikes (default: the subject's clip, "
                    "half a clip ahead; with several subjects none unless given: spikes take "
                    "limbs from the nearest performer)");
  synth->add_flag("--no-distractor", args->no_distractor, "no distractor: no spikes");
  synth->add_option("--keypoint-map", args->keypoint_map, "keypoint map for the clips' skeleton")
      ->capture_default_str();
  CLI::Option* cameras =
      synth->add_option("--cameras", args->cameras, "cameras on the ring (2..32)")
          ->capture_default_str();
  CLI::Option* radius =
      synth
          ->add_option("--radius", args->radius_m,
                       "ring radius in metres (0: fit the subject's path + 3 m, at least 4 m)")
          ->capture_default_str();
  synth
      ->add_option("--calibration", args->calibration,
                   "film with a calibrated rig's cameras instead of the ring (Pose2Sim TOML, or "
                   "OpenCV YAML/XML by extension), as mocap eval-pipeline --calibration does")
      ->check(CLI::ExistingFile);
  synth->add_option("--seed", args->seed, "master seed of every noise process")
      ->capture_default_str();
  synth
      ->add_option("--frames", args->frames,
                   "frames to generate (0: the clip once; the clip loops past its end)")
      ->capture_default_str();
  synth->add_flag("--loop", args->loop,
                  "with --zmq and no --frames: loop the clip until interrupted");
  synth->add_flag("--clean", args->clean,
                  "no noise at all: exact projections, every view delivered on time");
  SynthNoiseConfig& n = args->noise;
  synth
      ->add_option("--detector", args->detector,
                   "detector model: realistic (errors about 3 % of the person's image height, "
                   "drifting, per-camera offsets, gross errors, self-occlusion, weak confidence) "
                   "or white (Gaussian --noise-px, confidence from its sigma)")
      ->capture_default_str();
  synth->add_option("--noise-scale", n.noise_scale, "multiplies every detector error")
      ->capture_default_str();
  synth
      ->add_option("--noise-px", n.pixel_sigma_px,
                   "white detector: pixel noise sigma at the ring radius (grows with depth)")
      ->capture_default_str();
  synth
      ->add_option("--confidence-sigma-px", n.confidence_sigma_px,
                   "confidence = exp(-sigma^2 / (2 s^2)) with this s (default: the larger of 3 "
                   "and 1.5 x --noise-px)");
  synth->add_option("--dropout", n.dropout_prob, "probability a keypoint is missing in a view")
      ->capture_default_str();
  synth
      ->add_option("--swap-rate", n.swap_prob,
                   "probability per view and frame that a left/right swap starts")
      ->capture_default_str();
  synth
      ->add_option("--spike-rate", n.spike_rate,
                   "probability per frame that a mis-association spike starts")
      ->capture_default_str();
  synth->add_option("--max-spikes", n.max_spikes, "spikes at once at most")->capture_default_str();
  synth->add_option("--frame-drop", n.frame_drop_prob, "probability a camera drops a frame")
      ->capture_default_str();
  synth->add_option("--latency-ms", n.latency_ms, "mean delay from capture to arrival")
      ->capture_default_str();
  synth->add_option("--jitter-ms", n.jitter_ms, "arrival jitter (sigma)")->capture_default_str();
  synth->add_flag("--distractor-visible", n.distractor_visible,
                  "report the distractor as a second person in every view");
  synth->add_option("--rig-out", args->rig_out,
                    "write the rig's calibration (Pose2Sim TOML, or OpenCV by extension)");
  synth->add_option(
      "--json-out", args->json_out,
      "write DIR/pose/<camera>_json/<camera>_<frame>_keypoints.json, DIR/calibration/Calib.toml, "
      "DIR/ground_truth.bvh and DIR/ground_truth_keypoints.csv");
  synth->add_option("--session-out", args->session_out,
                    "write a session file (inputs in arrival order, ground truth)");
  synth->add_option("--zmq", args->zmq_endpoint,
                    "publish on this ZeroMQ endpoint (PUB bind), e.g. tcp://*:5555");
  synth->add_flag("--fast", args->fast,
                  "publish as fast as possible instead of at the capture pace");
  synth->callback([args, cameras, radius] {
    args->ring_given = cameras->count() > 0 || radius->count() > 0;
    throw CliExit{Run(*args)};
  });
}

}  // namespace mocap::cli
