// Start-up of the programs, as a user sees it: each iteration spawns one command and waits for
// it; the time is wall-clock (UseRealTime), and `max_rss_kb` is the child's peak resident set
// (wait4's ru_maxrss), the median over the iterations. The commands run no network, so they
// never load libtorch (libmocap_torch.so, denoise/torch_module.h); `mocap model info` loads the
// bundled model and shows the cost of the module. Run it on an idle machine:
//   build/bench/startup_bench --benchmark_repetitions=5 --benchmark_report_aggregates_only
#include <benchmark/benchmark.h>
#include <fcntl.h>
#include <spawn.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <string>
#include <vector>

extern char** environ;

namespace {

// Runs argv with stdout and stderr on /dev/null; returns its peak RSS in KB (-1 on failure).
long RunOnce(const std::vector<std::string>& argv) {
  std::vector<char*> args;
  for (const std::string& a : argv) args.push_back(const_cast<char*>(a.c_str()));
  args.push_back(nullptr);
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, 1, "/dev/null", O_WRONLY, 0);
  posix_spawn_file_actions_addopen(&actions, 2, "/dev/null", O_WRONLY, 0);
  pid_t pid = 0;
  const int error = posix_spawn(&pid, args[0], &actions, nullptr, args.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  if (error != 0) return -1;
  int status = 0;
  rusage usage{};
  if (wait4(pid, &status, 0, &usage) != pid || !WIFEXITED(status) || WEXITSTATUS(status) != 0)
    return -1;
  return usage.ru_maxrss;
}

void Start(benchmark::State& state, std::vector<std::string> argv) {
  std::vector<long> rss;
  for (auto _ : state) {
    const long kb = RunOnce(argv);
    if (kb < 0) {
      state.SkipWithError(("failed: " + argv[0]).c_str());
      return;
    }
    rss.push_back(kb);
  }
  std::nth_element(rss.begin(), rss.begin() + rss.size() / 2, rss.end());
  state.counters["max_rss_kb"] = static_cast<double>(rss[rss.size() / 2]);
}

const std::string kMocap = MOCAP_EXECUTABLE;
const std::string kClip = std::string(MOCAP_DATA_DIR) + "/clips/walk_normal.bvh";

BENCHMARK_CAPTURE(Start, mocap_version, {kMocap, "--version"})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MinTime(1.0);
BENCHMARK_CAPTURE(Start, mocap_bvh_info, {kMocap, "bvh", "info", kClip})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MinTime(1.0);
BENCHMARK_CAPTURE(Start, mocapd_version, {std::string(MOCAPD_EXECUTABLE), "--version"})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MinTime(1.0);
BENCHMARK_CAPTURE(Start, mocap_model_info_loads_libtorch,
                  {kMocap, "model", "info", std::string(MOCAP_MODELS_DIR) + "/default.pt"})
    ->Unit(benchmark::kMillisecond)
    ->UseRealTime()
    ->MinTime(1.0);

}  // namespace

BENCHMARK_MAIN();
