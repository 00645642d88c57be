// mocapd: the motion capture daemon. Reads a config (or runs the embedded default), then
// serves until SIGINT/SIGTERM, the end of a finite input, or --duration.
#include <signal.h>

#include <spdlog/spdlog.h>
#include <CLI/CLI.hpp>
#include <cstdio>
#include <iostream>
#include <optional>

#include "ik/input_error.h"
#include "service/clock.h"
#include "service/config.h"
#include "service/daemon.h"
#include "service/logging.h"

namespace {

void PrintSummary(const mocap::Config& c, const mocap::Daemon& d) {
  std::printf(
      "%s: OK\n  input: %s, %d cameras\n  skeleton: %d joints, subject %s\n"
      "  publish: %s (control %s)%s\n  viewer: %s\n  filter: %s (lookahead %d)\n  recording: %s\n",
      c.source.c_str(), mocap::SourceKindName(c.input.source), d.rig().size(),
      d.skeleton().num_joints(), c.skeleton.subject.c_str(), c.publish.data_endpoint.c_str(),
      c.publish.control_endpoint.c_str(), c.publish.curve_secret_key_file.empty() ? "" : ", CURVE",
      c.viewer.listen.empty() ? "off" : ("http://" + c.viewer.listen + "/").c_str(),
      c.filter.kind.c_str(), c.filter.lookahead,
      c.recording.enabled ? c.recording.dir.c_str() : "off");
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{
      "mocapd: real-time markerless motion capture. 2D keypoints from per-camera detectors are "
      "triangulated, fitted to a skeleton and filtered, and the skeleton is published over "
      "ZeroMQ (see docs/protocol.md). Without --config it runs the embedded default: the "
      "synthetic rig on a bundled clip, published on tcp://127.0.0.1:5570 (control 5571), with the "
      "live 3D viewer at http://127.0.0.1:8080/."};
  app.set_version_flag("--version", std::string("mocapd ") + MOCAP_VERSION);
  std::string config_path, check_path, data_endpoint, control_endpoint, log_level;
  std::optional<std::string> viewer_listen;
  bool print_default = false, log_json = false, record = false;
  double duration_s = 0;
  app.add_option("--config", config_path, "YAML config file (default: the embedded default)");
  app.add_option(
      "--check-config", check_path,
      "validate FILE and load what it names (calibration, skeleton, keypoint map, clips, keys; no "
      "sockets), print a summary and exit: 0 valid, 1 the error, naming its field");
  app.add_flag("--print-default-config", print_default,
               "print the embedded default config and exit");
  app.add_option("--data-endpoint", data_endpoint, "override publish.data_endpoint (PUB)");
  app.add_option("--control-endpoint", control_endpoint,
                 "override publish.control_endpoint (ROUTER)");
  app.add_option("--viewer-listen", viewer_listen,
                 "override viewer.listen (HOST:PORT of the live 3D viewer; \"\" turns it off)");
  app.add_option("--log-level", log_level, "override logging.level")
      ->check(CLI::IsMember({"trace", "debug", "info", "warn", "error", "off"}));
  app.add_flag("--log-json", log_json, "log JSON lines (overrides logging.json)");
  app.add_flag("--record", record, "record from the start (overrides recording.enabled)");
  app.add_option("--duration", duration_s, "stop after this many seconds (0: run until a signal)")
      ->check(CLI::NonNegativeNumber);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : 2;  // --help, --version: 0; a bad command line: 2, as mocap
  }

  if (print_default) {
    std::fputs(mocap::DefaultConfigYaml().c_str(), stdout);
    return 0;
  }
  try {
    if (!check_path.empty()) {
      // Everything but the sockets: the config, then the files it names, loaded as at start.
      spdlog::set_level(spdlog::level::warn);
      mocap::Daemon daemon(mocap::LoadConfig(check_path));
      PrintSummary(daemon.config(), daemon);
      return 0;
    }
    mocap::Config config =
        config_path.empty() ? mocap::DefaultConfig() : mocap::LoadConfig(config_path);
    if (!data_endpoint.empty()) config.publish.data_endpoint = data_endpoint;
    if (!control_endpoint.empty()) config.publish.control_endpoint = control_endpoint;
    if (viewer_listen) config.viewer.listen = *viewer_listen;
    if (!log_level.empty()) config.logging.level = log_level;
    if (log_json) config.logging.json = true;
    if (record) config.recording.enabled = true;
    mocap::CheckConfig(config);
    mocap::SetUpLogging(config.logging);

    // Signals go to this thread only (blocked before any thread starts, inherited by all).
    sigset_t signals;
    sigemptyset(&signals);
    sigaddset(&signals, SIGINT);
    sigaddset(&signals, SIGTERM);
    pthread_sigmask(SIG_BLOCK, &signals, nullptr);

    mocap::Daemon daemon(std::move(config));
    daemon.Start();
    const int64_t deadline =
        duration_s > 0 ? mocap::MonotonicNs() + static_cast<int64_t>(duration_s * mocap::kNsPerS)
                       : 0;
    for (;;) {
      timespec wait{0, 100 * 1000 * 1000};
      const int sig = sigtimedwait(&signals, nullptr, &wait);
      if (sig == SIGINT || sig == SIGTERM) {
        spdlog::info("{}: stopping", sig == SIGINT ? "SIGINT" : "SIGTERM");
        break;
      }
      if (daemon.finished()) {
        spdlog::info("input finished");
        break;
      }
      if (deadline != 0 && mocap::MonotonicNs() >= deadline) break;
    }
    daemon.Stop();
    spdlog::default_logger()->flush();
    // An input that failed is no success, however cleanly the rest stopped.
    const std::string source_error = daemon.source_error();
    if (!source_error.empty()) {
      std::cerr << "mocapd: " << source_error << "\n";
      return 1;
    }
    return 0;
  } catch (const mocap::InputError& e) {
    std::cerr << "mocapd: " << e.what() << "\n";
    return 1;
  } catch (const std::exception& e) {
    std::cerr << "mocapd: error: " << e.what() << "\n";
    return 1;
  }
}
