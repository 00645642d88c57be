#include "service/output/recorder.h"

#include <spdlog/spdlog.h>

#include <ctime>
#include <filesystem>

#include "ik/input_error.h"
#include "service/clock.h"

namespace mocap {

void CanonicalFrameBytes(const pb::Frame& frame, pb::Frame* scratch, std::string* bytes) {
  scratch->CopyFrom(frame);
  scratch->clear_publish_time_ns();
  scratch->clear_latency();
  scratch->clear_instance_id();
  scratch->SerializeToString(bytes);
}

Recorder::Recorder(const RecordingConfig& config, SessionHeader header, std::string config_yaml,
                   size_t queue_capacity)
    : config_(config),
      header_(std::move(header)),
      config_yaml_(std::move(config_yaml)),
      queue_(queue_capacity, FullPolicy::kDropOldest) {}

Recorder::~Recorder() { Stop(); }

std::string Recorder::RotatedPath() const {
  // base.mocap -> base-001.mocap, base-002.mocap, ...
  const std::filesystem::path base(base_path_);
  char suffix[16];
  std::snprintf(suffix, sizeof(suffix), "-%03llu", static_cast<unsigned long long>(files_));
  return (base.parent_path() / (base.stem().string() + suffix + base.extension().string()))
      .string();
}

void Recorder::OpenFile(const std::string& path) {
  SessionHeader header = header_;
  header.creation_time_unix_ns = RealtimeNs();
  auto writer = std::make_unique<SessionWriter>(path, header);
  writer->WriteOutput(0, 0, kConfigRecordType, config_yaml_);
  std::lock_guard<std::mutex> lock(mutex_);
  if (writer_) {
    records_before_ += writer_->records_written();
    bytes_before_ += writer_->bytes_written();
    writer_->Close();
  }
  writer_ = std::move(writer);
  current_records_ = writer_->records_written();
  current_bytes_ = writer_->bytes_written();
  current_path_ = path;
  file_start_ns_ = MonotonicNs();
  ++files_;
}

bool Recorder::Start(const std::string& path, std::string* error) {
  if (active_) {
    *error = "already recording to " + Status().path();
    return false;
  }
  if (thread_.joinable()) thread_.join();
  std::string target = path;
  if (target.empty()) {
    const std::time_t now = std::time(nullptr);
    std::tm tm;
    gmtime_r(&now, &tm);
    char stamp[32];
    std::strftime(stamp, sizeof(stamp), "%Y%m%d-%H%M%S", &tm);
    target =
        (std::filesystem::path(config_.dir) / (config_.prefix + "-" + stamp + ".mocap")).string();
  }
  try {
    std::error_code ec;
    const auto parent = std::filesystem::path(target).parent_path();
    if (!parent.empty()) std::filesystem::create_directories(parent, ec);
    {
      std::lock_guard<std::mutex> lock(mutex_);
      base_path_ = target;
      files_ = records_before_ = bytes_before_ = 0;
    }
    dropped_ = 0;
    OpenFile(target);
  } catch (const InputError& e) {
    *error = e.what();
    return false;
  }
  queue_.Reopen();  // closed by an earlier Stop()
  stop_ = false;
  active_ = true;
  thread_ = std::thread([this] { Run(); });
  spdlog::info("recording to {}", target);
  return true;
}

void Recorder::Stop() {
  if (!thread_.joinable()) return;
  active_ = false;
  stop_ = true;
  queue_.Close();
  thread_.join();
  std::lock_guard<std::mutex> lock(mutex_);
  if (writer_) {
    records_before_ += writer_->records_written();
    bytes_before_ += writer_->bytes_written();
    writer_->Close();
    writer_.reset();
    spdlog::info("recording closed: {} ({} records in {} files, {} dropped)", current_path_,
                 records_before_, files_, dropped_.load());
  }
}

pb::RecordingStatus Recorder::Status() const {
  pb::RecordingStatus s;
  std::lock_guard<std::mutex> lock(mutex_);
  s.set_active(active_.load());
  s.set_path(current_path_);
  // The writer's own counters belong to the writer thread: read the copies it publishes.
  const uint64_t records = records_before_ + (writer_ ? current_records_.load() : 0);
  const uint64_t bytes = bytes_before_ + (writer_ ? current_bytes_.load() : 0);
  s.set_records_written(records);
  s.set_bytes_written(bytes);
  s.set_files_written(files_);
  s.set_records_dropped(dropped_.load());
  return s;
}

void Recorder::Enqueue(std::unique_ptr<Item> item) {
  if (auto dropped = queue_.Push(std::move(item))) {
    if (*dropped) {
      if (!queue_.closed()) dropped_.fetch_add(1);
      pool_.Release(std::move(*dropped));
    }
  }
}

void Recorder::RecordInput(const CameraFrame2D& frame) {
  if (!active_) return;
  std::unique_ptr<Item> item = pool_.Acquire();
  item->kind = Item::Kind::kInput;
  item->frame = frame;
  Enqueue(std::move(item));
}

void Recorder::RecordOutput(const pb::Frame& frame) {
  if (!active_ || !config_.outputs) return;
  std::unique_ptr<Item> item = pool_.Acquire();
  item->kind = Item::Kind::kOutput;
  item->frame_number = frame.frame_number();
  item->time_ns = frame.capture_time_ns();
  CanonicalFrameBytes(frame, &scratch_, &item->bytes);
  Enqueue(std::move(item));
}

void Recorder::RecordTruth(int64_t frame_number, int64_t capture_time_ns,
                           const std::vector<double>& channels,
                           const std::vector<Eigen::Vector3d>& keypoints_m) {
  if (!active_) return;
  std::unique_ptr<Item> item = pool_.Acquire();
  item->kind = Item::Kind::kTruth;
  item->frame_number = frame_number;
  item->time_ns = capture_time_ns;
  item->channels = channels;
  item->keypoints_m = keypoints_m;
  Enqueue(std::move(item));
}

void Recorder::Run() {
  const double rotate_bytes = config_.rotate_mb * 1e6;
  const int64_t rotate_ns = static_cast<int64_t>(config_.rotate_minutes * 60 * kNsPerS);
  for (;;) {
    std::optional<std::unique_ptr<Item>> next = queue_.Pop(std::chrono::milliseconds(200));
    if (!next) {
      if (queue_.closed()) return;
      continue;
    }
    std::unique_ptr<Item> item = std::move(*next);
    try {
      SessionWriter* writer;
      {
        std::lock_guard<std::mutex> lock(mutex_);
        writer = writer_.get();
      }
      switch (item->kind) {
        case Item::Kind::kInput:
          writer->WriteInput(item->frame);
          break;
        case Item::Kind::kOutput:
          writer->WriteOutput(item->frame_number, item->time_ns, kOutputFrameType, item->bytes);
          break;
        case Item::Kind::kTruth:
          writer->WriteGroundTruth(item->frame_number, item->time_ns, item->channels,
                                   item->keypoints_m);
          break;
      }
      current_records_ = writer->records_written();
      current_bytes_ = writer->bytes_written();
      const bool too_big = rotate_bytes > 0 && writer->bytes_written() >= rotate_bytes;
      const bool too_old = rotate_ns > 0 && MonotonicNs() - file_start_ns_ >= rotate_ns;
      if (too_big || too_old) OpenFile(RotatedPath());
    } catch (const std::exception& e) {
      spdlog::error("recording: {}; recording stopped", e.what());
      active_ = false;
      pool_.Release(std::move(item));
      return;
    }
    pool_.Release(std::move(item));
  }
}

}  // namespace mocap
