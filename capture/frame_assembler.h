// FrameAssembler: groups per-camera frames into the sets of one instant.
//
// Cameras are grouped by frame number (hardware-synced rigs) or by capture timestamp within
// a tolerance (free-running cameras on a common clock). A set goes out when every camera has
// arrived, or when its wait has passed since its first frame arrived, or when `max_pending`
// sets are waiting; it then carries the cameras it has. Sets go out in capture order: a newer
// set waits behind an older one until that one goes out.
//
// The wait adapts to the rig (adaptive_timeout): a camera frame that has not come is either
// lost or late, and how late cameras get is what the last sets show. The assembler keeps the
// largest spread between a set's first and last camera (the largest lately: it decays by 1/64
// at every complete set, and a late frame raises it at once) and waits 1.5 times that, at
// least `min_timeout_ns` and at most `timeout_ns` (default 1.5 frame periods), where it
// starts. Cameras that arrive within 1 ms of each other then hold a set with a lost camera
// for about 1 ms, not 1.5 frame periods.
//
// Counted: late frames (for a set already gone out: dropped), duplicates (a camera twice in
// one set: the second dropped), out-of-order frames (older than that camera's previous frame
// but still in time: kept), missing camera frames (absent from the sets that went out),
// overflow (no room for a new set: dropped) and resyncs (frame numbers that jump back by more
// than `resync_frames`, e.g. a restarted rig: assembly starts over, the pending sets dropped).
//
// Memory is bounded (max_pending sets of num_cameras views, allocated as frames first fill
// them); nothing blocks and nothing reads a clock: the caller passes the time in, so replay
// and tests are deterministic. Not thread-safe: one thread pushes and pops.
#pragma once

#include <algorithm>
#include <cstdint>
#include <optional>
#include <vector>

#include "capture/keypoint_frame.h"

namespace mocap {

enum class AssemblyMode { kFrameNumber, kTimestamp };

struct FrameAssemblerConfig {
  int num_cameras = 0;
  AssemblyMode mode = AssemblyMode::kFrameNumber;
  int64_t frame_period_ns = 33'333'333;
  int64_t timeout_ns = 0;              // the longest wait; 0: 1.5 frame periods
  bool adaptive_timeout = true;        // false: every set waits timeout()
  int64_t min_timeout_ns = 0;          // the shortest adaptive wait; 0: 1 ms (or timeout())
  int64_t timestamp_tolerance_ns = 0;  // kTimestamp; 0: half a frame period
  int max_pending = 16;
  int64_t resync_frames = 90;

  // Throws InputError (source "frame assembler") naming the bad field.
  void Check() const;
  int64_t timeout() const { return timeout_ns > 0 ? timeout_ns : frame_period_ns * 3 / 2; }
  int64_t min_timeout() const {
    return std::min(min_timeout_ns > 0 ? min_timeout_ns : int64_t{1'000'000}, timeout());
  }
  int64_t tolerance() const {
    return timestamp_tolerance_ns > 0 ? timestamp_tolerance_ns : frame_period_ns / 2;
  }
};

struct AssemblerStats {
  uint64_t accepted = 0;
  uint64_t late = 0;
  uint64_t duplicate = 0;
  uint64_t out_of_order = 0;
  uint64_t invalid = 0;  // camera index outside the rig, or no frame number in kFrameNumber
  uint64_t overflow = 0;
  uint64_t resyncs = 0;
  uint64_t sets_complete = 0;
  uint64_t sets_partial = 0;
  uint64_t missing = 0;  // camera frames absent from emitted sets
  std::vector<uint64_t> missing_per_camera;
};

enum class PushResult { kAccepted, kOutOfOrder, kLate, kDuplicate, kInvalid, kOverflow };

class FrameAssembler {
 public:
  // Calls config.Check().
  explicit FrameAssembler(const FrameAssemblerConfig& config);

  // Copies `frame` into its set. kAccepted and kOutOfOrder keep it; the others drop it.
  PushResult Push(const CameraFrame2D& frame, int64_t now_ns);
  // Moves the oldest set into `out` when it is ready at `now_ns` (complete, timed out, or the
  // pending sets are at max_pending); false when none is. Call it until it returns false after
  // every Push and whenever NextDeadline() passes. `out`'s buffers are swapped with the
  // assembler's, so a caller that reuses `out` causes no allocation once warm.
  bool Pop(int64_t now_ns, FrameSet* out);
  // The oldest set, whatever its state (end of stream); false when nothing is pending.
  bool Flush(FrameSet* out);
  // When the oldest pending set times out (now, if it is ready); empty when none is pending.
  std::optional<int64_t> NextDeadline() const;
  // How long a set now waits for missing cameras after its first one arrived.
  int64_t wait_ns() const;

  int num_pending() const;
  const AssemblerStats& stats() const { return stats_; }
  const FrameAssemblerConfig& config() const { return config_; }

 private:
  struct Slot {
    bool used = false;
    int64_t key = 0;  // frame number, or reference capture time
    int64_t first_arrival_ns = 0;
    int64_t last_arrival_ns = 0;
    int num_present = 0;
    std::vector<uint8_t> present;
    std::vector<CameraFrame2D> views;
  };

  int Oldest() const;
  int FindSlot(const CameraFrame2D& frame) const;
  int NewSlot(int64_t key, int64_t now_ns);
  void Resync();
  void Emit(int slot, FrameSet* out);
  // A late frame for a set that went out: the spread that set needed.
  void LearnFromLateFrame(int64_t key, int64_t tolerance, int64_t now_ns);

  FrameAssemblerConfig config_;
  std::vector<Slot> slots_;
  AssemblerStats stats_;
  bool emitted_any_ = false;
  int64_t last_emitted_key_ = 0;
  std::vector<int64_t> last_key_;  // per camera: newest key accepted
  std::vector<uint8_t> has_last_key_;
  int64_t spread_ns_ = 0;  // the largest first-to-last camera spread lately (adaptive wait)
  struct Emitted {
    bool used = false;
    int64_t key = 0;
    int64_t first_arrival_ns = 0;
  };
  std::vector<Emitted> recent_;  // the last sets that went out (a ring): late frames' sets
  size_t next_recent_ = 0;
};

}  // namespace mocap
