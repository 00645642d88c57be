// mocap replay: a recorded session streamed back through the pipeline and published, as
// mocapd would; --verify compares every output frame with the one recorded.
#include <signal.h>

#include <spdlog/spdlog.h>
#include <cstdio>
#include <iostream>
#include <memory>
#include <optional>

#include "ik/input_error.h"
#include "service/cli/commands.h"
#include "service/clock.h"
#include "service/config.h"
#include "service/daemon.h"
#include "service/logging.h"
#include "service/sources/replay_source.h"

namespace mocap::cli {
namespace {

struct ReplayArgs {
  std::vector<std::string> files;
  bool fast = false;
  double speed = 1.0;
  bool loop = false;
  bool verify = false;
  std::string config;
  std::string data_endpoint, control_endpoint;
  std::optional<std::string> viewer_listen;
  std::string log_level = "warn";
};

int RunReplay(const ReplayArgs& args) {
  Config config = args.config.empty() ? DefaultConfig() : LoadConfig(args.config);
  config.input.source = SourceKind::kReplay;
  config.input.replay.files = args.files;
  config.input.replay.fast = args.fast;
  config.input.replay.speed = args.speed;
  config.input.replay.loop = args.loop && !args.verify;
  config.recording.enabled = false;
  if (!args.data_endpoint.empty()) config.publish.data_endpoint = args.data_endpoint;
  if (!args.control_endpoint.empty()) config.publish.control_endpoint = args.control_endpoint;
  if (args.viewer_listen) config.viewer.listen = *args.viewer_listen;
  config.logging.level = args.log_level;
  CheckConfig(config);
  SetUpLogging(config.logging, "mocap replay");

  sigset_t signals;
  sigemptyset(&signals);
  sigaddset(&signals, SIGINT);
  sigaddset(&signals, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);

  Daemon daemon(std::move(config));
  daemon.Start();
  std::fprintf(
      stderr, "mocap replay: %zu file(s) %s, publishing on %s (control %s)\n", args.files.size(),
      args.fast ? "as fast as possible" : ("at " + std::to_string(args.speed) + "x").c_str(),
      daemon.data_endpoint().c_str(), daemon.control_endpoint().c_str());
  const int64_t start = MonotonicNs();
  int64_t next_progress = start + kNsPerS;
  bool interrupted = false;
  while (!daemon.finished()) {
    timespec wait{0, 100 * 1000 * 1000};
    const int sig = sigtimedwait(&signals, nullptr, &wait);
    if (sig == SIGINT || sig == SIGTERM) {
      interrupted = true;
      break;
    }
    if (MonotonicNs() >= next_progress) {
      std::fprintf(stderr, "\r%llu frames",
                   static_cast<unsigned long long>(daemon.stats().frames_out.load()));
      next_progress += kNsPerS;
    }
  }
  daemon.Stop();
  const double seconds = static_cast<double>(MonotonicNs() - start) / kNsPerS;
  const uint64_t frames = daemon.stats().sets.load();
  std::fprintf(stderr, "\r");
  std::printf("replayed %llu camera frames into %llu frames in %.2f s (%.0f frames/s)%s\n",
              static_cast<unsigned long long>(daemon.stats().camera_frames.load()),
              static_cast<unsigned long long>(frames), seconds,
              seconds > 0 ? frames / seconds : 0.0, interrupted ? ", interrupted" : "");
  // A corrupt record ended the input early: no success, verified or not.
  if (const std::string error = daemon.source_error(); !error.empty()) {
    std::fprintf(stderr, "mocap replay: %s\n", error.c_str());
    return 1;
  }
  if (!args.verify) return 0;
  const ReplayVerifier& v = *daemon.verifier();
  if (interrupted) {
    std::printf("verify: interrupted after %llu frames\n",
                static_cast<unsigned long long>(v.compared()));
    return 1;
  }
  if (v.ok()) {
    std::printf("verify: all %llu output frames identical to the recording\n",
                static_cast<unsigned long long>(v.compared()));
    return 0;
  }
  if (v.compared() == 0 && v.extra() == 0)
    std::printf(
        "verify: the session holds no recorded output frames (recorded with recording.outputs: "
        "false?)\n");
  else
    std::printf(
        "verify: %llu of %llu frames differ (first at sequence %llu), %llu recorded frames not "
        "reproduced, %llu extra\n",
        static_cast<unsigned long long>(v.mismatched()),
        static_cast<unsigned long long>(v.compared()),
        static_cast<unsigned long long>(v.first_mismatch_sequence()),
        static_cast<unsigned long long>(v.missing()), static_cast<unsigned long long>(v.extra()));
  if (!v.first_difference().empty())
    std::printf("first difference (recorded -> replayed):\n%s", v.first_difference().c_str());
  return 1;
}

}  // namespace

void AddReplayCommands(CLI::App& app) {
  auto args = std::make_shared<ReplayArgs>();
  CLI::App* replay = app.add_subcommand(
      "replay",
      "Stream recorded session files (rotated parts in order) back through the pipeline and "
      "publish "
      "the result as mocapd does. The session's own rig, skeleton, keypoint map and processing "
      "settings are used, so the output is what the recording daemon produced; --verify checks "
      "that, "
      "frame by frame (exit status 1 on any difference). Exact for recordings that started with "
      "the "
      "daemon (mocapd --record or recording.enabled).");
  replay->add_option("files", args->files, "session files")->required()->check(CLI::ExistingFile);
  auto* fast =
      replay->add_flag("--fast", args->fast, "as fast as the pipeline runs (nothing dropped)");
  replay->add_option("--speed", args->speed, "playback speed factor (real time = 1)")
      ->check(CLI::PositiveNumber)
      ->excludes(fast);
  replay->add_flag("--loop", args->loop, "start again at the end (not with --verify)");
  replay->add_flag("--verify", args->verify, "compare every output frame with the recorded one");
  replay->add_option("--config", args->config,
                     "YAML config for publishing and logging (default: the embedded one)");
  replay->add_option("--data-endpoint", args->data_endpoint,
                     "PUB endpoint (default: the config's)");
  replay->add_option("--control-endpoint", args->control_endpoint,
                     "ROUTER endpoint (default: the config's)");
  replay->add_option("--viewer-listen", args->viewer_listen,
                     "HOST:PORT of the live viewer (default: the config's; \"\": none)");
  replay->add_option("--log-level", args->log_level, "log level")
      ->check(CLI::IsMember({"trace", "debug", "info", "warn", "error", "off"}))
      ->capture_default_str();
  replay->callback([args] { throw CliExit{RunReplay(*args)}; });
}

}  // namespace mocap::cli
