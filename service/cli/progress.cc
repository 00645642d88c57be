#include "service/cli/progress.h"

#include <unistd.h>

#include <algorithm>
#include <cmath>

namespace mocap::cli {

ProgressBar::ProgressBar(double interval_s)
    : interval_s_(interval_s), tty_(isatty(fileno(stderr))) {}

std::string ProgressBar::FormatDuration(double seconds) {
  if (!std::isfinite(seconds) || seconds < 0) return "?";
  const long s = std::lround(seconds);
  char buf[32];
  if (s >= 3600) {
    std::snprintf(buf, sizeof(buf), "%ldh%02ldm", s / 3600, (s / 60) % 60);
  } else if (s >= 60) {
    std::snprintf(buf, sizeof(buf), "%ldm%02lds", s / 60, s % 60);
  } else {
    std::snprintf(buf, sizeof(buf), "%lds", s);
  }
  return buf;
}

void ProgressBar::Update(double done, double total, double rate, const char* rate_unit,
                         double eta_s, const std::string& prefix, const std::string& suffix) {
  const auto now = std::chrono::steady_clock::now();
  const bool finished = done >= total;
  if (!finished && std::chrono::duration<double>(now - last_).count() < interval_s_) return;
  // Off a terminal (a log file), draw a line every 30 s instead of redrawing.
  if (!tty_ && !finished && std::chrono::duration<double>(now - last_).count() < 30.0) return;
  last_ = now;
  const double fraction = total > 0 ? std::clamp(done / total, 0.0, 1.0) : 1.0;
  if (eta_s < 0) {
    const double elapsed = std::chrono::duration<double>(now - start_).count();
    eta_s = fraction > 0 ? elapsed * (1 - fraction) / fraction : -1;
  }
  constexpr int kWidth = 24;
  const int filled = static_cast<int>(fraction * kWidth);
  std::string bar(filled, '#');
  bar += std::string(kWidth - filled, '.');
  std::fprintf(stderr, "%s%s [%s] %3.0f%% %.0f %s ETA %s %s%s", tty_ ? "\r" : "", prefix.c_str(),
               bar.c_str(), 100 * fraction, rate, rate_unit, FormatDuration(eta_s).c_str(),
               suffix.c_str(), tty_ ? "\x1b[K" : "\n");
  std::fflush(stderr);
  drawn_ = tty_;
}

void ProgressBar::Clear() {
  if (drawn_) std::fprintf(stderr, "\r\x1b[K");
  drawn_ = false;
}

}  // namespace mocap::cli
