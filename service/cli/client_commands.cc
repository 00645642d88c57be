// mocap echo | record-bvh | status | record start|stop | keygen: subscribers and control
// requests against a running mocapd.
#include <signal.h>
#include <unistd.h>

#include <google/protobuf/util/json_util.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <iostream>
#include <map>
#include <memory>
#include <vector>

#include "ik/bvh.h"
#include "ik/fk.h"
#include "ik/input_error.h"
#include "service/cli/commands.h"
#include "service/clients/cpp/client.h"
#include "service/clients/cpp/curve_keys.h"
#include "service/clock.h"
#include "service/output/skeleton_wire.h"
#include "service/pipeline/stats.h"

namespace mocap::cli {
namespace {

std::atomic<bool> g_interrupted{false};

void OnSignal(int) { g_interrupted = true; }

void CatchSignals() {
  struct sigaction action = {};
  action.sa_handler = OnSignal;
  sigaction(SIGINT, &action, nullptr);
  sigaction(SIGTERM, &action, nullptr);
}

struct EndpointArgs {
  std::string data = "tcp://127.0.0.1:5570";
  std::string control = "tcp://127.0.0.1:5571";
  std::string server_key_file;

  void Add(CLI::App* app) {
    app->add_option("--data-endpoint", data, "mocapd's PUB endpoint")->capture_default_str();
    app->add_option("--control-endpoint", control, "mocapd's ROUTER endpoint")
        ->capture_default_str();
    app->add_option("--server-key", server_key_file,
                    "mocapd's CURVE public key file (when it binds beyond loopback)");
  }
  ClientOptions Options() const {
    ClientOptions options;
    options.data_endpoint = data;
    options.control_endpoint = control;
    if (!server_key_file.empty()) options.server_public_key = ReadCurvePublicKey(server_key_file);
    return options;
  }
};

// Stops after --duration seconds or --frames frames (0: never), or at Ctrl-C.
struct StopArgs {
  double duration_s = 0;
  int64_t frames = 0;
  void Add(CLI::App* app) {
    app->add_option("--duration", duration_s, "stop after this many seconds (0: at Ctrl-C)")
        ->check(CLI::NonNegativeNumber);
    app->add_option("--frames", frames, "stop after this many frames (0: no limit)")
        ->check(CLI::NonNegativeNumber);
  }
};

// ---------------------------------------------------------------------------------- echo

struct SubjectView {
  uint64_t frames = 0, frames_in_interval = 0;
  uint64_t missed = 0;
  std::vector<int64_t> pipeline_ns, network_ns, e2e_ns;
  pb::TrackingState tracking = pb::TRACKING_UNKNOWN;
  uint32_t views = 0;
  float reprojection_px = 0;
};

int RunEcho(const EndpointArgs& endpoints, const StopArgs& stop, double interval_s) {
  CatchSignals();
  Client client(endpoints.Options());
  const bool tty = isatty(STDOUT_FILENO);
  std::map<std::string, SubjectView> subjects;
  const int64_t start = MonotonicNs();
  int64_t interval_start = start;
  int64_t next_sync = start;
  int lines_drawn = 0;
  uint64_t total_frames = 0;
  std::printf("mocap echo: %s (control %s), waiting for the server...\n", endpoints.data.c_str(),
              endpoints.control.c_str());
  std::fflush(stdout);

  auto draw = [&](int64_t now) {
    const double dt_s = static_cast<double>(now - interval_start) / kNsPerS;
    std::vector<std::string> lines;
    char line[512];
    const ClientCounters& c = client.counters();
    std::snprintf(line, sizeof(line),
                  "server %016llx  %s  synced %s  subjects %d  restarts %llu  reconnects %llu",
                  static_cast<unsigned long long>(client.info().instance_id()),
                  client.info().source().c_str(), client.synced() ? "yes" : "no",
                  client.info().subjects_size(), static_cast<unsigned long long>(c.restarts),
                  static_cast<unsigned long long>(c.reconnects));
    lines.push_back(line);
    for (auto& [name, s] : subjects) {
      const double fps = dt_s > 0 ? s.frames_in_interval / dt_s : 0;
      std::snprintf(
          line, sizeof(line),
          "  %-12s %6.1f fps  e2e p50 %6.2f p99 %6.2f ms (pipeline %5.2f, network %5.2f)  "
          "drops %-6llu %-12s views %u  reproj %.2f px",
          name.c_str(), fps, Percentile(&s.e2e_ns, 50) / 1e6, Percentile(&s.e2e_ns, 99) / 1e6,
          Percentile(&s.pipeline_ns, 50) / 1e6, Percentile(&s.network_ns, 50) / 1e6,
          static_cast<unsigned long long>(s.missed), TrackingStateName(s.tracking), s.views,
          s.reprojection_px);
      lines.push_back(line);
      s.frames_in_interval = 0;
      s.pipeline_ns.clear();
      s.network_ns.clear();
      s.e2e_ns.clear();
    }
    if (tty && lines_drawn > 0) std::printf("\033[%dA", lines_drawn);
    for (const std::string& l : lines) std::printf("%s%s\n", tty ? "\033[K" : "", l.c_str());
    std::fflush(stdout);
    lines_drawn = static_cast<int>(lines.size());
    interval_start = now;
  };

  while (!g_interrupted) {
    const int64_t now = MonotonicNs();
    if (stop.duration_s > 0 && now - start >= static_cast<int64_t>(stop.duration_s * kNsPerS))
      break;
    if (stop.frames > 0 && static_cast<int64_t>(total_frames) >= stop.frames) break;
    if (now >= next_sync && client.synced()) {
      client.SyncClock(3, 200);
      next_sync = now + 10 * kNsPerS;
    }
    if (now - interval_start >= static_cast<int64_t>(interval_s * kNsPerS)) draw(now);
    std::optional<ClientEvent> event = client.Next(50);
    if (!event) continue;
    switch (event->kind) {
      case ClientEvent::kSynced:
        next_sync = MonotonicNs();
        break;
      case ClientEvent::kRestart:
        if (!tty) std::printf("server restarted: re-syncing\n");
        subjects.clear();
        break;
      case ClientEvent::kSilent:
        if (!tty) std::printf("server silent: reconnecting\n");
        break;
      case ClientEvent::kSubject: {
        // A line of its own, above the table on a terminal (redrawn below it next time).
        const pb::SubjectEvent& e = event->subject_event;
        const bool lost = e.kind() == pb::SubjectEvent::LOST;
        if (lost) subjects.erase(e.subject());
        if (tty && lines_drawn > 0) std::printf("\033[%dA\033[J", lines_drawn);
        lines_drawn = 0;
        std::printf("subject %s %s at frame %lld (%zu tracked)\n", e.subject().c_str(),
                    lost ? "lost" : "appeared", static_cast<long long>(e.frame_number()),
                    client.skeletons().size());
        std::fflush(stdout);
        break;
      }
      case ClientEvent::kFrame: {
        const pb::Frame& frame = *event->frame;
        ++total_frames;
        const int64_t receive_server_clock = RealtimeNs() + client.clock_offset_ns();
        const int64_t network_ns = receive_server_clock - frame.publish_time_ns();
        for (const pb::SubjectPose& pose : frame.subjects()) {
          SubjectView& s = subjects[pose.subject()];
          ++s.frames;
          ++s.frames_in_interval;
          s.missed += event->missed_before;
          s.tracking = pose.tracking();
          s.views = pose.views();
          s.reprojection_px = pose.reprojection_error_px();
          s.pipeline_ns.push_back(frame.latency().pipeline_ns());
          s.network_ns.push_back(network_ns);
          s.e2e_ns.push_back(frame.latency().pipeline_ns() + network_ns);
        }
        break;
      }
      default:
        break;
    }
  }
  draw(MonotonicNs());
  const ClientCounters& c = client.counters();
  std::printf("mocap echo: %llu frames, %llu missed in %llu gaps, %llu restarts, %llu reconnects\n",
              static_cast<unsigned long long>(c.frames),
              static_cast<unsigned long long>(c.missed_frames),
              static_cast<unsigned long long>(c.gaps), static_cast<unsigned long long>(c.restarts),
              static_cast<unsigned long long>(c.reconnects));
  return c.frames > 0 ? 0 : 1;
}

// ---------------------------------------------------------------------------- record-bvh

// The same joints, parents, channels and end sites: a definition whose bone lengths alone
// changed (a new fit of the performer's bones) goes on in the same file.
bool SameJoints(const pb::SkeletonDef& a, const pb::SkeletonDef& b) {
  auto same = [](const auto& x, const auto& y) {
    return x.size() == y.size() && std::equal(x.begin(), x.end(), y.begin());
  };
  return same(a.joint_names(), b.joint_names()) && same(a.parents(), b.parents()) &&
         same(a.channel_orders(), b.channel_orders()) && same(a.end_sites(), b.end_sites()) &&
         same(a.translating_joints(), b.translating_joints());
}

// One subject's take as it arrives.
struct RecordedSubject {
  pb::SkeletonDef def;
  Skeleton skeleton;
  Motion motion;
  LocalPose local;
  std::vector<double> channels, previous;
  uint64_t last_sequence = 0;
  uint64_t repeated = 0;  // frames it was not in (lost, or missed by the client): held
  bool ended = false;     // its skeleton changed joints: the file ends there
};

int RunRecordBvh(const EndpointArgs& endpoints, const StopArgs& stop, const std::string& out,
                 std::string subject, bool all, const std::string& units) {
  CatchSignals();
  const double scale = units == "m" ? 1.0 : units == "mm" ? 1000.0 : 100.0;
  Client client(endpoints.Options());
  std::map<std::string, RecordedSubject> takes;
  const int64_t start = MonotonicNs();
  int64_t frames = 0;
  std::fprintf(stderr, "mocap record-bvh: recording %s to %s, Ctrl-C to stop\n",
               all ? "every subject" : subject.empty() ? "the first subject" : subject.c_str(),
               all ? SubjectPath(out, "SUBJECT").c_str() : out.c_str());
  while (!g_interrupted) {
    if (stop.duration_s > 0 &&
        MonotonicNs() - start >= static_cast<int64_t>(stop.duration_s * kNsPerS))
      break;
    if (stop.frames > 0 && frames >= stop.frames) break;
    std::optional<ClientEvent> event = client.Next(100);
    if (!event) continue;
    if (event->kind == ClientEvent::kRestart && !takes.empty()) {
      std::fprintf(stderr, "mocap record-bvh: the server restarted; keeping what was recorded\n");
      break;
    }
    if (event->kind != ClientEvent::kFrame) continue;
    const pb::Frame& frame = *event->frame;
    bool recorded = false;
    for (const pb::SubjectPose& pose : frame.subjects()) {
      if (!all && !subject.empty() && pose.subject() != subject) continue;
      const pb::SkeletonDef* def = client.skeleton(pose.subject());
      if (def == nullptr || def->revision() != pose.skeleton_revision()) continue;  // not yet
      auto [it, first] = takes.try_emplace(pose.subject());
      RecordedSubject& take = it->second;
      if (take.ended) continue;
      if (first) {
        subject = pose.subject();  // without --all: this one from now on
        take.motion.frame_time_s =
            client.info().frame_rate_hz() > 0 ? 1.0 / client.info().frame_rate_hz() : 1.0 / 30;
      }
      if (first || def->revision() != take.def.revision()) {
        if (!first && !SameJoints(take.def, *def)) {
          std::fprintf(stderr,
                       "mocap record-bvh: the skeleton of %s changed its joints; its file ends "
                       "here\n",
                       pose.subject().c_str());
          take.ended = true;
          continue;
        }
        // New bone lengths (the daemon fitted them to the performer): the file takes the
        // latest; the rotations recorded so far are the same either way.
        take.def = *def;
        take.skeleton = SkeletonFromDef(take.def, scale);
        take.motion.num_channels = take.skeleton.num_channels();  // the joints are the same
        take.channels.resize(take.skeleton.num_channels());
      }
      if (!LocalPoseFromWire(take.skeleton, take.def, pose, scale, &take.local)) continue;
      ChannelsFromLocalPose(take.skeleton, take.local,
                            take.previous.empty() ? nullptr : take.previous.data(),
                            take.channels.data());
      // BVH frames are evenly spaced: a frame the subject was not in repeats its last one.
      const uint64_t repeat =
          take.previous.empty() || frame.sequence() <= take.last_sequence
              ? 0
              : std::min<uint64_t>(frame.sequence() - take.last_sequence - 1, 1000);
      for (uint64_t i = 0; i < repeat; ++i)
        take.motion.values.insert(take.motion.values.end(), take.previous.begin(),
                                  take.previous.end());
      take.repeated += repeat;
      take.motion.values.insert(take.motion.values.end(), take.channels.begin(),
                                take.channels.end());
      take.motion.num_frames += static_cast<int>(repeat) + 1;
      take.previous = take.channels;
      take.last_sequence = frame.sequence();
      recorded = true;
      if (!all) break;
    }
    if (recorded) ++frames;
  }
  if (takes.empty()) {
    std::fprintf(stderr, "mocap record-bvh: nothing received; %s not written\n", out.c_str());
    return 1;
  }
  for (const auto& [name, take] : takes) {
    if (take.motion.num_frames == 0) continue;
    const std::string path = all ? SubjectPath(out, name) : out;
    WriteBvh(path, take.skeleton, take.motion);
    std::printf("%s: %s, %d frames at %.3f fps (%llu repeated: missed or not tracked), %d joints, "
                "units %s, skeleton revision %u\n",
                path.c_str(), name.c_str(), take.motion.num_frames, take.motion.fps(),
                static_cast<unsigned long long>(take.repeated), take.skeleton.num_joints(),
                units.c_str(), take.def.revision());
  }
  return 0;
}

// ------------------------------------------------------------------------ status / record

void PrintJson(const google::protobuf::Message& message) {
  std::string json;
  google::protobuf::util::JsonPrintOptions options;
  options.add_whitespace = true;
  options.preserve_proto_field_names = true;
  options.always_print_primitive_fields = true;  // a counter at 0 is a figure, not a gap
  google::protobuf::util::MessageToJsonString(message, &json, options);
  std::fputs(json.c_str(), stdout);
}

void PrintStatus(const pb::Status& s) {
  const pb::PipelineStats& st = s.stats();
  std::printf("instance %016llx  source %s  filter %s  uptime %.1f s  last sequence %llu\n",
              static_cast<unsigned long long>(s.info().instance_id()), s.info().source().c_str(),
              s.info().filter().c_str(), s.uptime_ns() / 1e9,
              static_cast<unsigned long long>(s.last_sequence()));
  if (!s.source_error().empty()) std::printf("input stopped: %s\n", s.source_error().c_str());
  std::printf(
      "fps in %.1f out %.1f  latency p50 %.2f ms p99 %.2f ms  reproj %.2f px  ik cost %.3g\n",
      st.fps_in(), st.fps_out(), st.latency_p50_ns() / 1e6, st.latency_p99_ns() / 1e6,
      st.reprojection_error_px(), st.ik_cost());
  std::printf(
      "drops: input queue %llu, output queue %llu; incomplete sets %llu, late frames %llu, "
      "duplicate frames %llu, frames with no room for their set %llu\n",
      static_cast<unsigned long long>(st.input_queue_drops()),
      static_cast<unsigned long long>(st.output_queue_drops()),
      static_cast<unsigned long long>(st.incomplete_sets()),
      static_cast<unsigned long long>(st.late_frames()),
      static_cast<unsigned long long>(st.duplicate_frames()),
      static_cast<unsigned long long>(st.overflow_frames()));
  std::printf("bad messages: malformed %llu, oversized %llu, wrong layout %llu, invalid %llu\n",
              static_cast<unsigned long long>(st.malformed_messages()),
              static_cast<unsigned long long>(st.oversized_messages()),
              static_cast<unsigned long long>(st.wrong_layout_messages()),
              static_cast<unsigned long long>(st.invalid_messages()));
  std::printf("ik: failures %llu, outlier keypoints dropped %llu\n",
              static_cast<unsigned long long>(st.ik_failures()),
              static_cast<unsigned long long>(st.ik_outlier_keypoints()));
  std::printf("cameras: %u of %d active\n", s.active_cameras(), s.cameras_size());
  for (const pb::CameraStatus& c : s.cameras())
    std::printf("  %-12s %-8s frames %llu used %llu  last %.0f ms ago\n", c.name().c_str(),
                c.active() ? "active" : "INACTIVE",
                static_cast<unsigned long long>(c.frames_received()),
                static_cast<unsigned long long>(c.frames_used()),
                c.last_frame_age_ns() < 0 ? -1.0 : c.last_frame_age_ns() / 1e6);
  const pb::ViewerStatus& v = s.viewer();
  if (v.enabled())
    std::printf(
        "viewer: %s  clients %u  frames sent %llu dropped %llu  refused connections %llu  "
        "malformed messages %llu  http requests %llu (bad %llu)\n",
        v.url().c_str(), v.clients(), static_cast<unsigned long long>(v.frames_sent()),
        static_cast<unsigned long long>(v.frames_dropped()),
        static_cast<unsigned long long>(v.refused_connections()),
        static_cast<unsigned long long>(v.malformed_messages()),
        static_cast<unsigned long long>(v.http_requests()),
        static_cast<unsigned long long>(v.bad_requests()));
  else
    std::printf("viewer: off\n");
  const pb::RecordingStatus& r = s.recording();
  if (r.active())
    std::printf("recording: %s (%llu records, %.1f MB, %llu files)\n", r.path().c_str(),
                static_cast<unsigned long long>(r.records_written()), r.bytes_written() / 1e6,
                static_cast<unsigned long long>(r.files_written()));
  else
    std::printf("recording: off\n");
}

pb::ControlReply RequestOrThrow(const EndpointArgs& endpoints, pb::ControlRequest request,
                                int timeout_ms) {
  Client client(endpoints.Options());
  auto reply = client.Request(std::move(request), timeout_ms);
  if (!reply)
    throw std::runtime_error("no answer from " + endpoints.control + " within " +
                             std::to_string(timeout_ms) + " ms (is mocapd running?)");
  return *reply;
}

}  // namespace

void AddClientCommands(CLI::App& app) {
  {
    auto endpoints = std::make_shared<EndpointArgs>();
    auto stop = std::make_shared<StopArgs>();
    auto interval = std::make_shared<double>(1.0);
    CLI::App* echo = app.add_subcommand(
        "echo",
        "Live view of what mocapd publishes: per subject fps, end-to-end latency (last camera "
        "frame at the server -> here: pipeline + network), dropped frames, tracking state");
    endpoints->Add(echo);
    stop->Add(echo);
    echo->add_option("--interval", *interval, "seconds between updates")
        ->check(CLI::PositiveNumber);
    echo->callback([=] { throw CliExit{RunEcho(*endpoints, *stop, *interval)}; });
  }
  {
    auto endpoints = std::make_shared<EndpointArgs>();
    auto stop = std::make_shared<StopArgs>();
    auto out = std::make_shared<std::string>();
    auto subject = std::make_shared<std::string>();
    auto units = std::make_shared<std::string>("cm");
    CLI::App* rec = app.add_subcommand(
        "record-bvh",
        "Subscribe and write what arrives as a BVH file (Blender imports it); stops at "
        "Ctrl-C, --duration or --frames. A subject whose bone lengths the daemon fits anew "
        "(skeleton_revision) goes on in the same file, written with the latest lengths");
    endpoints->Add(rec);
    stop->Add(rec);
    rec->add_option("--out", *out, "BVH file to write")->required();
    auto all = std::make_shared<bool>(false);
    rec->add_option("--subject", *subject, "subject to record (default: the first)");
    rec->add_flag("--all", *all,
                  "every subject, one file each: OUT_<subject>.bvh (take.bvh -> "
                  "take_subject_1.bvh, ...), each from its first frame to its last, frames "
                  "it was not tracked in holding its last pose")
        ->excludes(rec->get_option("--subject"));
    rec->add_option("--units", *units, "length unit of the file")
        ->check(CLI::IsMember({"m", "cm", "mm"}))
        ->capture_default_str();
    rec->callback([=] { throw CliExit{RunRecordBvh(*endpoints, *stop, *out, *subject, *all, *units)}; });
  }
  {
    auto endpoints = std::make_shared<EndpointArgs>();
    auto json = std::make_shared<bool>(false);
    CLI::App* status = app.add_subcommand("status", "Ask a running mocapd for its status");
    endpoints->Add(status);
    status->add_flag("--json", *json, "print the Status message as JSON");
    status->callback([=] {
      pb::ControlRequest request;
      request.mutable_status();
      const pb::ControlReply reply = RequestOrThrow(*endpoints, std::move(request), 2000);
      if (*json)
        PrintJson(reply.status());
      else
        PrintStatus(reply.status());
    });
  }
  {
    CLI::App* record = app.add_subcommand("record", "Start or stop recording in a running mocapd");
    record->require_subcommand(1);
    auto endpoints = std::make_shared<EndpointArgs>();
    auto path = std::make_shared<std::string>();
    CLI::App* start =
        record->add_subcommand("start", "Start recording (inputs and outputs) to a session file");
    endpoints->Add(start);
    start->add_option("--path", *path,
                      "file to write (default: the daemon's recording.dir and naming)");
    CLI::App* stop = record->add_subcommand("stop", "Stop recording and close the file");
    endpoints->Add(stop);
    auto run = [endpoints, path](bool begin) {
      pb::ControlRequest request;
      if (begin)
        request.mutable_start_recording()->set_path(*path);
      else
        request.mutable_stop_recording();
      const pb::ControlReply reply = RequestOrThrow(*endpoints, std::move(request), 3000);
      if (!reply.ok()) {
        std::cerr << "mocap record: " << reply.error() << "\n";
        throw CliExit{1};
      }
      const pb::RecordingStatus& r = reply.recording();
      std::printf("%s %s (%llu records)\n", begin ? "recording to" : "stopped recording",
                  r.path().c_str(), static_cast<unsigned long long>(r.records_written()));
    };
    start->callback([run] { run(true); });
    stop->callback([run] { run(false); });
  }
  {
    auto base = std::make_shared<std::string>();
    CLI::App* keygen = app.add_subcommand(
        "keygen",
        "Make a CURVE key pair: BASE.secret for mocapd (publish.curve.secret_key_file), "
        "BASE.pub for its clients (--server-key)");
    keygen->add_option("base", *base, "path without extension")->required();
    keygen->callback([base] {
      WriteCurveKeyFiles(*base, GenerateCurveKeyPair());
      std::printf("wrote %s.secret (keep private) and %s.pub\n", base->c_str(), base->c_str());
    });
  }
}

}  // namespace mocap::cli
