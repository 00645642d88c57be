#include "capture/frame_assembler.h"

#include <cmath>
#include <utility>

#include "ik/input_error.h"

namespace mocap {
namespace {

int64_t AbsDiff(int64_t a, int64_t b) { return a > b ? a - b : b - a; }

}  // namespace

void FrameAssemblerConfig::Check() const {
  const std::string source = "frame assembler";
  if (num_cameras < 1 || num_cameras > 32) {
    throw InputError(source, "num_cameras: " + std::to_string(num_cameras) + " is not in 1..32");
  }
  if (frame_period_ns <= 0) throw InputError(source, "frame_period_ns: must be positive");
  if (timeout_ns < 0) throw InputError(source, "timeout_ns: must not be negative");
  if (min_timeout_ns < 0) throw InputError(source, "min_timeout_ns: must not be negative");
  if (timestamp_tolerance_ns < 0)
    throw InputError(source, "timestamp_tolerance_ns: must not be negative");
  if (mode == AssemblyMode::kTimestamp && tolerance() * 2 > frame_period_ns) {
    throw InputError(source,
                     "timestamp_tolerance_ns: more than half a frame period would merge frames");
  }
  if (max_pending < 1 || max_pending > 1024)
    throw InputError(source, "max_pending: not in 1..1024");
  if (resync_frames < 1) throw InputError(source, "resync_frames: must be positive");
}

FrameAssembler::FrameAssembler(const FrameAssemblerConfig& config) : config_(config) {
  config_.Check();
  slots_.resize(config_.max_pending);
  for (Slot& s : slots_) {
    s.present.assign(config_.num_cameras, 0);
    s.views.resize(config_.num_cameras);
  }
  stats_.missing_per_camera.assign(config_.num_cameras, 0);
  last_key_.assign(config_.num_cameras, 0);
  has_last_key_.assign(config_.num_cameras, 0);
  // Until the rig has shown how far apart its cameras arrive, a set waits the whole timeout.
  spread_ns_ = config_.timeout();
  recent_.resize(config_.max_pending);
}

int64_t FrameAssembler::wait_ns() const {
  if (!config_.adaptive_timeout) return config_.timeout();
  return std::clamp(spread_ns_ + spread_ns_ / 2, config_.min_timeout(), config_.timeout());
}

void FrameAssembler::LearnFromLateFrame(int64_t key, int64_t tolerance, int64_t now_ns) {
  for (const Emitted& e : recent_) {
    if (e.used && AbsDiff(e.key, key) <= tolerance) {
      spread_ns_ = std::max(spread_ns_, now_ns - e.first_arrival_ns);
      return;
    }
  }
}

int FrameAssembler::num_pending() const {
  int n = 0;
  for (const Slot& s : slots_) n += s.used;
  return n;
}

int FrameAssembler::Oldest() const {
  int best = -1;
  for (int i = 0; i < static_cast<int>(slots_.size()); ++i) {
    if (slots_[i].used && (best < 0 || slots_[i].key < slots_[best].key)) best = i;
  }
  return best;
}

int FrameAssembler::FindSlot(const CameraFrame2D& frame) const {
  int best = -1;
  int64_t best_distance = 0;
  for (int i = 0; i < static_cast<int>(slots_.size()); ++i) {
    const Slot& s = slots_[i];
    if (!s.used) continue;
    if (config_.mode == AssemblyMode::kFrameNumber) {
      if (s.key == frame.frame_number) return i;
    } else {
      const int64_t d = AbsDiff(s.key, frame.capture_time_ns);
      if (d <= config_.tolerance() && (best < 0 || d < best_distance)) {
        best = i;
        best_distance = d;
      }
    }
  }
  return best;
}

int FrameAssembler::NewSlot(int64_t key, int64_t now_ns) {
  for (int i = 0; i < static_cast<int>(slots_.size()); ++i) {
    Slot& s = slots_[i];
    if (s.used) continue;
    s.used = true;
    s.key = key;
    s.first_arrival_ns = now_ns;
    s.last_arrival_ns = now_ns;
    s.num_present = 0;
    std::fill(s.present.begin(), s.present.end(), 0);
    return i;
  }
  return -1;
}

void FrameAssembler::Resync() {
  ++stats_.resyncs;
  for (Slot& s : slots_) s.used = false;
  for (Emitted& e : recent_) e.used = false;
  emitted_any_ = false;
  std::fill(has_last_key_.begin(), has_last_key_.end(), 0);
}

PushResult FrameAssembler::Push(const CameraFrame2D& frame, int64_t now_ns) {
  const int c = frame.camera;
  const bool by_number = config_.mode == AssemblyMode::kFrameNumber;
  if (c < 0 || c >= config_.num_cameras || (by_number && frame.frame_number < 0)) {
    ++stats_.invalid;
    return PushResult::kInvalid;
  }
  const int64_t key = by_number ? frame.frame_number : frame.capture_time_ns;
  const int64_t tolerance = by_number ? 0 : config_.tolerance();
  const int64_t resync_span =
      by_number ? config_.resync_frames : config_.resync_frames * config_.frame_period_ns;

  int slot = FindSlot(frame);
  if (slot < 0 && emitted_any_ && key <= last_emitted_key_ + tolerance) {
    if (last_emitted_key_ - key <= resync_span) {
      LearnFromLateFrame(key, tolerance, now_ns);
      ++stats_.late;
      return PushResult::kLate;
    }
    Resync();
  }
  if (slot < 0) {
    slot = NewSlot(key, now_ns);
    if (slot < 0) {
      ++stats_.overflow;
      return PushResult::kOverflow;
    }
  }
  Slot& s = slots_[slot];
  if (s.present[c]) {
    ++stats_.duplicate;
    return PushResult::kDuplicate;
  }
  s.present[c] = 1;
  ++s.num_present;
  s.last_arrival_ns = std::max(s.last_arrival_ns, now_ns);
  s.views[c] = frame;
  ++stats_.accepted;
  PushResult result = PushResult::kAccepted;
  if (has_last_key_[c] && key < last_key_[c]) {
    ++stats_.out_of_order;
    result = PushResult::kOutOfOrder;
  } else {
    last_key_[c] = key;
    has_last_key_[c] = 1;
  }
  return result;
}

void FrameAssembler::Emit(int index, FrameSet* out) {
  Slot& s = slots_[index];
  const int n = config_.num_cameras;
  if (out->num_cameras() != n) out->views.resize(n);
  out->present.resize(n);
  std::swap(out->views, s.views);
  std::swap(out->present, s.present);
  out->num_present = s.num_present;
  out->first_arrival_ns = s.first_arrival_ns;
  // Mean capture time, as offsets from the first view (no overflow on epoch timestamps).
  int64_t reference = 0;
  bool have_reference = false;
  int64_t offset_sum = 0;
  for (int c = 0; c < n; ++c) {
    if (!out->present[c]) continue;
    const int64_t t = out->views[c].capture_time_ns;
    if (!have_reference) {
      reference = t;
      have_reference = true;
    }
    offset_sum += t - reference;
  }
  out->capture_time_ns = reference + (s.num_present > 0 ? offset_sum / s.num_present : 0);
  if (config_.mode == AssemblyMode::kFrameNumber) {
    out->frame_number = s.key;
  } else {
    out->frame_number = static_cast<int64_t>(
        std::llround(static_cast<double>(s.key) / static_cast<double>(config_.frame_period_ns)));
  }
  if (s.num_present == n) {
    ++stats_.sets_complete;
    spread_ns_ = std::max(s.last_arrival_ns - s.first_arrival_ns, spread_ns_ - spread_ns_ / 64);
  } else {
    ++stats_.sets_partial;
    for (int c = 0; c < n; ++c) {
      if (!out->present[c]) {
        ++stats_.missing;
        ++stats_.missing_per_camera[c];
      }
    }
  }
  recent_[next_recent_] = Emitted{true, s.key, s.first_arrival_ns};
  next_recent_ = (next_recent_ + 1) % recent_.size();
  last_emitted_key_ = s.key;
  emitted_any_ = true;
  s.used = false;
  // The slot got the caller's old buffers: make them the right size for the next set.
  if (static_cast<int>(s.views.size()) != n) s.views.resize(n);
  s.present.assign(n, 0);
}

bool FrameAssembler::Pop(int64_t now_ns, FrameSet* out) {
  const int oldest = Oldest();
  if (oldest < 0) return false;
  const Slot& s = slots_[oldest];
  const bool ready = s.num_present == config_.num_cameras ||
                     now_ns - s.first_arrival_ns >= wait_ns() ||
                     num_pending() >= config_.max_pending;
  if (!ready) return false;
  Emit(oldest, out);
  return true;
}

bool FrameAssembler::Flush(FrameSet* out) {
  const int oldest = Oldest();
  if (oldest < 0) return false;
  Emit(oldest, out);
  return true;
}

std::optional<int64_t> FrameAssembler::NextDeadline() const {
  const int oldest = Oldest();
  if (oldest < 0) return std::nullopt;
  const Slot& s = slots_[oldest];
  if (s.num_present == config_.num_cameras || num_pending() >= config_.max_pending) {
    return s.first_arrival_ns;
  }
  return s.first_arrival_ns + wait_ns();
}

}  // namespace mocap
