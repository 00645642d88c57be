#include "capture/keypoint_message.h"

#include <cmath>
#include <iostream>

#include "ik/input_error.h"
#include "mocap.pb.h"

namespace mocap {

const char* DropReasonName(DropReason reason) {
  switch (reason) {
    case DropReason::kMalformed:
      return "malformed";
    case DropReason::kUnknownCamera:
      return "unknown camera";
    case DropReason::kWrongLayout:
      return "wrong layout";
    case DropReason::kWrongSize:
      return "wrong keypoint count";
    case DropReason::kBadValue:
      return "NaN, infinite or negative value";
    case DropReason::kImageSize:
      return "image size differs from the calibration";
  }
  return "?";
}

uint64_t InputStats::total_dropped() const {
  uint64_t n = 0;
  for (uint64_t d : dropped) n += d;
  return n;
}

RateLimitedLog::RateLimitedLog(Sink sink, int64_t interval_ns)
    : sink_(std::move(sink)), interval_ns_(interval_ns) {
  if (!sink_) sink_ = [](const std::string& line) { std::cerr << line << "\n"; };
}

void RateLimitedLog::Log(int64_t now_ns, const std::string& line) {
  if (logged_ && now_ns - last_ns_ < interval_ns_) {
    ++suppressed_;
    return;
  }
  if (suppressed_ > 0) {
    sink_(line + " (and " + std::to_string(suppressed_) + " more since the last line)");
  } else {
    sink_(line);
  }
  suppressed_ = 0;
  logged_ = true;
  last_ns_ = now_ns;
}

Keypoints2DDecoder::Keypoints2DDecoder(const Rig& rig, const KeypointLayout& layout,
                                       DecoderOptions options)
    : rig_(rig),
      layout_(layout),
      options_(std::move(options)),
      log_(options_.log_sink, options_.log_interval_ns),
      message_(std::make_unique<pb::Keypoints2D>()) {}

Keypoints2DDecoder::~Keypoints2DDecoder() = default;

bool Keypoints2DDecoder::Drop(DropReason reason, int64_t now_ns, const std::string& detail) {
  ++stats_.dropped[static_cast<int>(reason)];
  log_.Log(now_ns,
           std::string("keypoints: dropped a message (") + DropReasonName(reason) + "): " + detail);
  return false;
}

bool Keypoints2DDecoder::Decode(const void* data, size_t size, int64_t arrival_time_ns,
                                CameraFrame2D* frame) {
  if (size > static_cast<size_t>(INT32_MAX) ||
      !message_->ParseFromArray(data, static_cast<int>(size))) {
    return Drop(DropReason::kMalformed, arrival_time_ns, std::to_string(size) + " bytes");
  }
  return FromMessage(*message_, arrival_time_ns, frame);
}

bool Keypoints2DDecoder::FromMessage(const pb::Keypoints2D& m, int64_t arrival_time_ns,
                                     CameraFrame2D* frame) {
  const int camera = rig_.Find(m.camera());
  if (camera < 0)
    return Drop(DropReason::kUnknownCamera, arrival_time_ns, "camera '" + m.camera() + "'");
  if (!m.layout().empty() && FindKeypointLayout(m.layout()) != &layout_) {
    return Drop(
        DropReason::kWrongLayout, arrival_time_ns,
        "camera '" + m.camera() + "': layout '" + m.layout() + "', expected " + layout_.name);
  }
  const Camera& cam = rig_.cameras[camera];
  if ((m.image_width() != 0 && m.image_width() != cam.width) ||
      (m.image_height() != 0 && m.image_height() != cam.height)) {
    return Drop(DropReason::kImageSize, arrival_time_ns,
                "camera '" + m.camera() + "': " + std::to_string(m.image_width()) + "x" +
                    std::to_string(m.image_height()) + ", calibration " +
                    std::to_string(cam.width) + "x" + std::to_string(cam.height));
  }
  const int values_per_person = 3 * layout_.size();
  for (int p = 0; p < m.people_size(); ++p) {
    const auto& kp = m.people(p).keypoints();
    if (kp.size() != values_per_person) {
      return Drop(DropReason::kWrongSize, arrival_time_ns,
                  "camera '" + m.camera() + "': person " + std::to_string(p) + " has " +
                      std::to_string(kp.size()) + " values, " + layout_.name + " needs " +
                      std::to_string(values_per_person));
    }
    for (int i = 0; i < kp.size(); ++i) {
      if (!std::isfinite(kp[i]) || (i % 3 == 2 && kp[i] < 0.0f)) {
        return Drop(DropReason::kBadValue, arrival_time_ns,
                    "camera '" + m.camera() + "': person " + std::to_string(p) + ", value " +
                        std::to_string(i) + " is " + std::to_string(kp[i]));
      }
    }
  }
  frame->camera = camera;
  frame->frame_number = m.frame_number();
  frame->capture_time_ns = m.capture_time_ns();
  frame->arrival_time_ns = arrival_time_ns;
  frame->Resize(&layout_, m.people_size());
  const double margin = options_.out_of_image_margin_px;
  for (int p = 0; p < m.people_size(); ++p) {
    const auto& kp = m.people(p).keypoints();
    Span<Keypoint2D> out = frame->person(p);
    for (int k = 0; k < layout_.size(); ++k) {
      Keypoint2D& o = out[k];
      o.x = kp[3 * k];
      o.y = kp[3 * k + 1];
      o.confidence = kp[3 * k + 2];
      if (o.detected() && !cam.InImage(o.x, o.y, margin)) {
        o = Keypoint2D{};
        ++stats_.keypoints_out_of_image;
      }
    }
    frame->track_ids[p] = m.people(p).track_id();
  }
  ++stats_.accepted;
  return true;
}

void ToMessage(const CameraFrame2D& frame, const Rig& rig, pb::Keypoints2D* m) {
  MOCAP_CHECK(frame.camera >= 0 && frame.camera < rig.size() && frame.layout);
  const Camera& cam = rig.cameras[frame.camera];
  m->set_camera(cam.name);
  m->set_frame_number(frame.frame_number);
  m->set_capture_time_ns(frame.capture_time_ns);
  m->set_layout(frame.layout->name);
  m->set_image_width(cam.width);
  m->set_image_height(cam.height);
  // Reuse the people already there (keeps their buffers).
  while (m->people_size() > frame.num_people) m->mutable_people()->RemoveLast();
  while (m->people_size() < frame.num_people) m->add_people();
  for (int p = 0; p < frame.num_people; ++p) {
    pb::Person2D* person = m->mutable_people(p);
    person->set_track_id(frame.track_ids[p]);
    auto* values = person->mutable_keypoints();
    values->Resize(3 * frame.num_keypoints(), 0.0f);
    const Span<const Keypoint2D> kp = frame.person(p);
    for (int k = 0; k < frame.num_keypoints(); ++k) {
      values->Set(3 * k, kp[k].x);
      values->Set(3 * k + 1, kp[k].y);
      values->Set(3 * k + 2, kp[k].confidence);
    }
  }
}

std::string SerializeKeypoints2D(const CameraFrame2D& frame, const Rig& rig) {
  pb::Keypoints2D m;
  ToMessage(frame, rig, &m);
  return m.SerializeAsString();
}

}  // namespace mocap
