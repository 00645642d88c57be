#include "service/pipeline/stats.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "service/clock.h"

namespace mocap {

int64_t Percentile(std::vector<int64_t>* samples, double p) {
  if (samples->empty()) return 0;
  const size_t n = samples->size();
  size_t rank = static_cast<size_t>(std::ceil(p / 100.0 * n));
  rank = std::clamp<size_t>(rank, 1, n) - 1;
  std::nth_element(samples->begin(), samples->begin() + rank, samples->end());
  return (*samples)[rank];
}

PipelineStatsCollector::PipelineStatsCollector(size_t max_latency_samples)
    : max_latency_samples_(max_latency_samples) {
  latencies_.reserve(max_latency_samples_);
}

int PipelineStatsCollector::RegisterCamera(const std::string& name) {
  std::lock_guard<std::mutex> lock(mutex_);
  for (size_t i = 0; i < cameras_.size(); ++i)
    if (cameras_[i].name == name) return static_cast<int>(i);
  cameras_.push_back({name});
  return static_cast<int>(cameras_.size()) - 1;
}

int PipelineStatsCollector::CameraIndex(const std::string& name) const {
  std::lock_guard<std::mutex> lock(mutex_);
  for (size_t i = 0; i < cameras_.size(); ++i)
    if (cameras_[i].name == name) return static_cast<int>(i);
  return -1;
}

void PipelineStatsCollector::CameraFrame(int camera, int64_t arrival_ns) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (camera < 0 || camera >= static_cast<int>(cameras_.size())) return;
  ++cameras_[camera].frames;
  cameras_[camera].last_arrival_ns = arrival_ns;
}

void PipelineStatsCollector::CameraUsed(int camera) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (camera < 0 || camera >= static_cast<int>(cameras_.size())) return;
  ++cameras_[camera].used;
}

void PipelineStatsCollector::AddSolve(double reprojection_error_px, double ik_cost) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (std::isfinite(reprojection_error_px)) {
    reprojection_sum_ += reprojection_error_px;
    ++reprojections_;
  }
  if (std::isfinite(ik_cost)) {
    ik_cost_sum_ += ik_cost;
    ++ik_costs_;
  }
}

void PipelineStatsCollector::AddLatency(int64_t pipeline_ns) {
  std::lock_guard<std::mutex> lock(mutex_);
  if (latencies_.size() < max_latency_samples_) latencies_.push_back(pipeline_ns);
}

void PipelineStatsCollector::CloseInterval(int64_t now_ns) {
  std::lock_guard<std::mutex> lock(mutex_);
  const uint64_t sets_now = sets.load(), out_now = frames_out.load();
  if (interval_start_ns_ >= 0 && now_ns > interval_start_ns_) {
    const double dt_s = static_cast<double>(now_ns - interval_start_ns_) / kNsPerS;
    closed_.set_fps_in((sets_now - sets_at_start_) / dt_s);
    closed_.set_fps_out((out_now - frames_out_at_start_) / dt_s);
    closed_.set_latency_p50_ns(Percentile(&latencies_, 50));
    closed_.set_latency_p99_ns(Percentile(&latencies_, 99));
    closed_.set_reprojection_error_px(reprojections_ ? reprojection_sum_ / reprojections_ : 0.0);
    closed_.set_ik_cost(ik_costs_ ? ik_cost_sum_ / ik_costs_ : 0.0);
    any_closed_ = true;
  }
  interval_start_ns_ = now_ns;
  sets_at_start_ = sets_now;
  frames_out_at_start_ = out_now;
  latencies_.clear();
  reprojection_sum_ = ik_cost_sum_ = 0;
  reprojections_ = ik_costs_ = 0;
}

pb::PipelineStats PipelineStatsCollector::Stats(int64_t now_ns) const {
  pb::PipelineStats s;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    s = closed_;
    if (!any_closed_ && now_ns > interval_start_ns_ && interval_start_ns_ >= 0) {
      const double dt_s = static_cast<double>(now_ns - interval_start_ns_) / kNsPerS;
      s.set_fps_in((sets.load() - sets_at_start_) / dt_s);
      s.set_fps_out((frames_out.load() - frames_out_at_start_) / dt_s);
      std::vector<int64_t> latencies = latencies_;
      s.set_latency_p50_ns(Percentile(&latencies, 50));
      s.set_latency_p99_ns(Percentile(&latencies, 99));
      s.set_reprojection_error_px(reprojections_ ? reprojection_sum_ / reprojections_ : 0.0);
      s.set_ik_cost(ik_costs_ ? ik_cost_sum_ / ik_costs_ : 0.0);
    }
  }
  s.set_frames_in(camera_frames.load());
  s.set_frames_out(frames_out.load());
  s.set_input_queue_drops(input_queue_drops.load());
  s.set_output_queue_drops(output_queue_drops.load());
  s.set_malformed_messages(malformed.load());
  s.set_oversized_messages(oversized.load());
  s.set_wrong_layout_messages(wrong_layout.load());
  s.set_invalid_messages(invalid.load());
  s.set_incomplete_sets(incomplete_sets.load());
  s.set_ik_failures(ik_failures.load());
  s.set_ik_outlier_keypoints(ik_outliers.load());
  s.set_late_frames(late_frames.load());
  s.set_duplicate_frames(duplicate_frames.load());
  s.set_overflow_frames(overflow_frames.load());
  return s;
}

std::vector<pb::CameraStatus> PipelineStatsCollector::Cameras(int64_t now_ns,
                                                              int64_t active_window_ns) const {
  std::lock_guard<std::mutex> lock(mutex_);
  std::vector<pb::CameraStatus> out;
  out.reserve(cameras_.size());
  for (const Camera& c : cameras_) {
    pb::CameraStatus s;
    s.set_name(c.name);
    s.set_frames_received(c.frames);
    s.set_frames_used(c.used);
    s.set_last_frame_age_ns(c.last_arrival_ns < 0 ? -1 : now_ns - c.last_arrival_ns);
    s.set_active(c.last_arrival_ns >= 0 && now_ns - c.last_arrival_ns <= active_window_ns);
    out.push_back(std::move(s));
  }
  return out;
}

std::string PipelineStatsCollector::StatsLine(int64_t now_ns) const {
  const pb::PipelineStats s = Stats(now_ns);
  char line[512];
  std::snprintf(line, sizeof(line),
                "stats: fps in %.1f out %.1f | latency p50 %.2f ms p99 %.2f ms | reproj %.2f px | "
                "ik cost %.3g | drops in %llu out %llu | incomplete %llu late %llu duplicate %llu "
                "overflow %llu | bad msgs %llu "
                "(malformed %llu oversized %llu layout %llu invalid %llu) | ik failures %llu "
                "outliers %llu",
                s.fps_in(), s.fps_out(), s.latency_p50_ns() / 1e6, s.latency_p99_ns() / 1e6,
                s.reprojection_error_px(), s.ik_cost(),
                static_cast<unsigned long long>(s.input_queue_drops()),
                static_cast<unsigned long long>(s.output_queue_drops()),
                static_cast<unsigned long long>(s.incomplete_sets()),
                static_cast<unsigned long long>(s.late_frames()),
                static_cast<unsigned long long>(s.duplicate_frames()),
                static_cast<unsigned long long>(s.overflow_frames()),
                static_cast<unsigned long long>(s.malformed_messages() + s.oversized_messages() +
                                                s.wrong_layout_messages() + s.invalid_messages()),
                static_cast<unsigned long long>(s.malformed_messages()),
                static_cast<unsigned long long>(s.oversized_messages()),
                static_cast<unsigned long long>(s.wrong_layout_messages()),
                static_cast<unsigned long long>(s.invalid_messages()),
                static_cast<unsigned long long>(s.ik_failures()),
                static_cast<unsigned long long>(s.ik_outlier_keypoints()));
  return line;
}

}  // namespace mocap
