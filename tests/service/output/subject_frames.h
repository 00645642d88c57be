// Test helpers for multi-subject output: small skeleton definitions, poses, subject events and
// OutputFrames that carry them, and a Publisher on loopback ports driven from the test.
#pragma once

#include <atomic>
#include <memory>
#include <string>
#include <thread>
#include <vector>
#include <zmq.hpp>

#include "mocap.pb.h"
#include "service/clock.h"
#include "service/output/publisher.h"
#include "service/pipeline/stats.h"

namespace mocap::test {

// Root (translating) -> Hips (translating) -> Spine -> Spine_End (End Site), metres.
inline pb::SkeletonDef SubjectDef(const std::string& subject, uint32_t revision = 1,
                                  double spine_m = 0.3) {
  pb::SkeletonDef def;
  def.set_subject(subject);
  def.set_revision(revision);
  const char* names[] = {"Root", "Hips", "Spine", "Spine_End"};
  const int parents[] = {-1, 0, 1, 2};
  const double up_m[] = {0, 0.9, spine_m, 0.2};
  for (int j = 0; j < 4; ++j) {
    def.add_joint_names(names[j]);
    def.add_parents(parents[j]);
    pb::Vec3* o = def.add_rest_offsets_m();
    o->set_y(up_m[j]);
    def.add_channel_orders(j == 3 ? "" : "ZXY");
    def.add_humanoid_bones(j == 1 ? "Hips" : (j == 2 ? "Spine" : ""));
    def.add_end_sites(j == 3);
  }
  def.add_translating_joints(0);
  def.add_translating_joints(1);
  return def;
}

// A pose of SubjectDef's skeleton standing at x_m.
inline pb::SubjectPose SubjectPoseAt(const std::string& subject, double x_m,
                                     uint32_t revision = 1) {
  pb::SubjectPose pose;
  pose.set_subject(subject);
  pose.set_tracking(pb::TRACKING_OK);
  pose.set_views(4);
  pose.set_skeleton_revision(revision);
  pose.mutable_root_translation_m()->set_x(x_m);
  for (int j = 0; j < 4; ++j) {
    pose.add_local_rotations()->set_w(1);
    pose.add_joint_confidence(1.0f);
  }
  pb::Vec3* root = pose.add_local_translations_m();
  root->set_x(x_m);
  pb::Vec3* hips = pose.add_local_translations_m();
  hips->set_y(0.9);
  return pose;
}

inline pb::SubjectEvent SubjectEventOf(const std::string& subject, pb::SubjectEvent::Kind kind,
                                       int64_t frame_number) {
  pb::SubjectEvent event;
  event.set_subject(subject);
  event.set_kind(kind);
  event.set_frame_number(frame_number);
  return event;
}

// A Frame numbered `sequence` (frame_number = sequence + 1000) that carries `subjects`, made now.
inline std::unique_ptr<OutputFrame> OutputFrameWith(uint64_t sequence, uint64_t instance_id,
                                                    const std::vector<std::string>& subjects) {
  auto out = std::make_unique<OutputFrame>();
  out->last_arrival_ns = out->enqueue_ns = MonotonicNs();
  out->frame.set_sequence(sequence);
  out->frame.set_frame_number(static_cast<int64_t>(sequence) + 1000);
  out->frame.set_instance_id(instance_id);
  for (size_t i = 0; i < subjects.size(); ++i)
    *out->frame.add_subjects() = SubjectPoseAt(subjects[i], static_cast<double>(i));
  return out;
}

class NoControl : public ControlHandler {
 public:
  explicit NoControl(pb::ServerInfo info) : info_(std::move(info)) {}
  pb::Status GetStatus() override {
    pb::Status status;
    *status.mutable_info() = info_;
    return status;
  }
  bool StartRecording(const std::string&, pb::RecordingStatus*, std::string* error) override {
    *error = "no recorder";
    return false;
  }
  bool StopRecording(pb::RecordingStatus*, std::string* error) override {
    *error = "no recorder";
    return false;
  }

 private:
  pb::ServerInfo info_;
};

inline pb::ServerInfo TestServerInfo(uint64_t instance_id) {
  pb::ServerInfo info;
  info.set_protocol_version(pb::PROTOCOL_VERSION_CURRENT);
  info.set_instance_id(instance_id);
  info.set_frame_rate_hz(100);
  info.set_source("test");
  return info;
}

// A Publisher on loopback ports the system picks, fed by Push. Heartbeats and the periodic
// re-publish every `info_interval_s` (large by default: only the frames' changes go out).
class TestPublisher {
 public:
  explicit TestPublisher(uint64_t instance_id, double info_interval_s = 1000)
      : info_(TestServerInfo(instance_id)), control_(info_) {
    PublishConfig config;
    config.data_endpoint = "tcp://127.0.0.1:*";
    config.control_endpoint = "tcp://127.0.0.1:*";
    config.heartbeat_interval_s = info_interval_s;
    config.info_interval_s = info_interval_s;
    config.send_hwm = 1000;
    LoggingConfig logging;
    logging.stats_interval_s = 0;
    publisher_ =
        std::make_unique<Publisher>(context_, config, logging, &stats_, &control_, &queue_, &pool_);
    publisher_->Bind();
  }
  ~TestPublisher() { publisher_->Stop(); }

  Publisher& publisher() { return *publisher_; }
  zmq::context_t& context() { return context_; }
  const pb::ServerInfo& info() const { return info_; }
  uint64_t instance_id() const { return info_.instance_id(); }
  void Push(std::unique_ptr<OutputFrame> frame) { queue_.Push(std::move(frame)); }

 private:
  zmq::context_t context_{1};
  pb::ServerInfo info_;
  NoControl control_;
  PipelineStatsCollector stats_;
  OutputQueue queue_{1024, FullPolicy::kBlock};
  OutputPool pool_;
  std::unique_ptr<Publisher> publisher_;
};

// Plays a scripted crowd on a TestPublisher from a thread of its own, 100 frames/s, in cycles of
// 40 frames: subject_1 is always there; subject_2 appears on frame 10 of each cycle and is lost
// after frame 29 (its definition's revision counts the appearances).
class SubjectScript {
 public:
  explicit SubjectScript(TestPublisher& publisher) : publisher_(publisher) {}
  ~SubjectScript() { Stop(); }

  void Start() {
    publisher_.publisher().SetInfo(publisher_.info());
    publisher_.publisher().Start();
    thread_ = std::thread([this] { Run(); });
  }
  void Stop() {
    stop_ = true;
    if (thread_.joinable()) thread_.join();
  }

 private:
  void Run() {
    uint32_t revision = 0;
    for (uint64_t sequence = 1; !stop_; ++sequence) {
      const uint64_t k = (sequence - 1) % 40;
      std::vector<std::string> subjects = {"subject_1"};
      if (k >= 10 && k < 30) subjects.push_back("subject_2");
      auto out = OutputFrameWith(sequence, publisher_.instance_id(), subjects);
      const int64_t frame_number = out->frame.frame_number();
      if (sequence == 1) {
        out->skeletons.push_back(SubjectDef("subject_1"));
        out->events.push_back(
            SubjectEventOf("subject_1", pb::SubjectEvent::APPEARED, frame_number));
      }
      if (k == 10) {
        out->skeletons.push_back(SubjectDef("subject_2", ++revision));
        out->events.push_back(
            SubjectEventOf("subject_2", pb::SubjectEvent::APPEARED, frame_number));
      }
      if (k == 30)
        out->events.push_back(
            SubjectEventOf("subject_2", pb::SubjectEvent::LOST, frame_number - 1));
      publisher_.Push(std::move(out));
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
  }

  TestPublisher& publisher_;
  std::atomic<bool> stop_{false};
  std::thread thread_;
};

}  // namespace mocap::test
