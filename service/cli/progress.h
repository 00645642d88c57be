// A one-line progress bar on stderr: fraction done, a rate, the time left.
#pragma once

#include <chrono>
#include <cstdio>
#include <string>

namespace mocap::cli {

class ProgressBar {
 public:
  // Redraws at most every `interval_s`; only when stderr is a terminal unless `always`.
  explicit ProgressBar(double interval_s = 0.25);

  // done/total units; `rate` and `rate_unit` (e.g. 2450, "samples/s"); eta_s < 0 to derive
  // it from the elapsed time; `suffix` is appended (e.g. "loss 12.3").
  void Update(double done, double total, double rate, const char* rate_unit, double eta_s,
              const std::string& prefix, const std::string& suffix = "");
  // Clears the line (so the next printf starts clean).
  void Clear();

  static std::string FormatDuration(double seconds);

 private:
  double interval_s_;
  bool tty_;
  bool drawn_ = false;
  std::chrono::steady_clock::time_point last_{};
  std::chrono::steady_clock::time_point start_ = std::chrono::steady_clock::now();
};

}  // namespace mocap::cli
