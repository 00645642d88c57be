// The recorder: writes what the pipeline consumed and produced to session files (the
// capture module's format, capture/session.h) on its own thread, so the disk never stalls a
// frame. Records, in the order the processing thread handled them:
//   - a config record first (output of type kConfigRecordType: the processing settings as
//     YAML), so a replay runs the stages exactly as the recording daemon did;
//   - every camera frame as it entered frame assembly, stamped with the pipeline clock;
//   - every output frame in canonical form (CanonicalFrameBytes: no wall-clock fields);
//   - ground truth, when the source knows it (the synthetic rig).
// Files rotate by size or age; each starts with its own header and config record. The writer
// hands every record to the operating system at once, so a killed daemon leaves a file that
// reads back to its last whole record.
#pragma once

#include <Eigen/Core>
#include <atomic>
#include <cstdint>
#include <memory>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "capture/keypoint_frame.h"
#include "capture/session.h"
#include "mocap.pb.h"
#include "service/bounded_queue.h"
#include "service/config.h"

namespace mocap {

inline constexpr char kOutputFrameType[] = "mocap.pb.Frame";
inline constexpr char kConfigRecordType[] = "mocapd.config.yaml";

// The bytes of `frame` without its wall-clock fields (publish_time_ns, latency) and without
// the instance id: what a replay must reproduce exactly. `scratch` is reused.
void CanonicalFrameBytes(const pb::Frame& frame, pb::Frame* scratch, std::string* bytes);

class Recorder {
 public:
  // `header` is written at the top of every file (creation time updated); `config_yaml` is
  // the config record's text.
  Recorder(const RecordingConfig& config, SessionHeader header, std::string config_yaml,
           size_t queue_capacity = 4096);
  ~Recorder();
  Recorder(const Recorder&) = delete;
  Recorder& operator=(const Recorder&) = delete;

  // Opens a file (`path`, or "<dir>/<prefix>-<UTC time>.mocap" when empty) and starts the
  // writer thread. False + *error when already recording or the file cannot be created.
  bool Start(const std::string& path, std::string* error);
  // Writes what is queued, closes the file, stops the thread. No-op when not recording.
  void Stop();
  bool active() const { return active_.load(); }
  pb::RecordingStatus Status() const;

  // Called on the processing thread; they copy what they need and return at once (a full queue
  // drops the oldest record and counts it). No-ops when not recording.
  void RecordInput(const CameraFrame2D& frame);
  void RecordOutput(const pb::Frame& frame);
  void RecordTruth(int64_t frame_number, int64_t capture_time_ns,
                   const std::vector<double>& channels,
                   const std::vector<Eigen::Vector3d>& keypoints_m);

 private:
  struct Item {
    enum class Kind { kInput, kOutput, kTruth } kind = Kind::kInput;
    CameraFrame2D frame;
    int64_t frame_number = 0, time_ns = 0;
    std::string bytes;
    std::vector<double> channels;
    std::vector<Eigen::Vector3d> keypoints_m;
  };

  void Run();
  void Enqueue(std::unique_ptr<Item> item);
  void OpenFile(const std::string& path);  // writer thread or Start; throws InputError
  std::string RotatedPath() const;

  RecordingConfig config_;
  SessionHeader header_;
  std::string config_yaml_;
  BoundedQueue<std::unique_ptr<Item>> queue_;
  ObjectPool<Item> pool_;
  pb::Frame scratch_;  // processing thread only

  mutable std::mutex mutex_;  // guards writer_, the names and counters below
  std::unique_ptr<SessionWriter> writer_;
  std::string base_path_, current_path_;
  int64_t file_start_ns_ = 0;
  uint64_t files_ = 0, records_ = 0, bytes_ = 0, records_before_ = 0, bytes_before_ = 0;
  std::atomic<uint64_t> dropped_{0};
  std::atomic<uint64_t> current_records_{0}, current_bytes_{0};  // of the open file
  std::atomic<bool> active_{false};
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

}  // namespace mocap
