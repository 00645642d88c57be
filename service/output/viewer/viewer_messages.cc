#include "service/output/viewer/viewer_messages.h"

#include <fmt/format.h>

#include <cmath>
#include <iterator>
#include <nlohmann/json.hpp>

#include "ik/input_error.h"
#include "service/output/skeleton_wire.h"

namespace mocap {
namespace {

using nlohmann::json;

json Vec(const Eigen::Vector3d& v) { return json::array({v.x(), v.y(), v.z()}); }

// JSON has no NaN or infinity: they go out as null.
void AppendNumber(double value, const char* format, std::string* out) {
  if (!std::isfinite(value)) {
    out->append("null");
    return;
  }
  fmt::format_to(std::back_inserter(*out), fmt::runtime(format), value);
}

void AppendString(const std::string& text, std::string* out) {
  out->append(json(text).dump(-1, ' ', false, json::error_handler_t::replace));
}

}  // namespace

std::string ViewerInfoMessage(const pb::ServerInfo& info) {
  json subjects = json::array();
  for (const std::string& s : info.subjects()) subjects.push_back(s);
  const json message = {
      {"type", "info"},
      {"protocol_version", info.protocol_version()},
      {"instance_id", fmt::format("{:016x}", info.instance_id())},
      {"frame_rate_hz", info.frame_rate_hz()},
      {"software_version", info.software_version()},
      {"source", info.source()},
      {"filter", info.filter()},
      {"lookahead_frames", info.lookahead_frames()},
      {"subjects", subjects},
      {"coordinate_system", {{"up", "y"}, {"handedness", "right"}, {"unit_m", 1.0}}}};
  return message.dump(-1, ' ', false, json::error_handler_t::replace);
}

std::string ViewerSkeletonMessage(const pb::SkeletonDef& def) {
  std::vector<bool> translating(static_cast<size_t>(def.joint_names_size()), false);
  for (const int j : def.translating_joints())
    if (j >= 0 && j < def.joint_names_size()) translating[static_cast<size_t>(j)] = true;
  json joints = json::array();
  for (int j = 0; j < def.joint_names_size(); ++j) {
    const pb::Vec3 o = j < def.rest_offsets_m_size() ? def.rest_offsets_m(j) : pb::Vec3();
    joints.push_back(
        {{"name", def.joint_names(j)},
         {"parent", j < def.parents_size() ? def.parents(j) : -1},
         {"offset_m", json::array({o.x(), o.y(), o.z()})},
         {"end_site", j < def.end_sites_size() && def.end_sites(j)},
         {"translating", static_cast<bool>(translating[static_cast<size_t>(j)])},
         {"humanoid_bone", j < def.humanoid_bones_size() ? def.humanoid_bones(j) : ""}});
  }
  const json message = {{"type", "skeleton"},
                        {"subject", def.subject()},
                        {"revision", def.revision()},
                        {"joints", joints}};
  return message.dump(-1, ' ', false, json::error_handler_t::replace);
}

std::string ViewerSubjectMessage(const pb::SubjectEvent& event) {
  const char* kind = event.kind() == pb::SubjectEvent::APPEARED ? "appeared"
                     : event.kind() == pb::SubjectEvent::LOST   ? "lost"
                                                                : "unknown";
  const json message = {{"type", "subject"},
                        {"subject", event.subject()},
                        {"event", kind},
                        {"frame_number", event.frame_number()}};
  return message.dump(-1, ' ', false, json::error_handler_t::replace);
}

std::string ViewerCamerasMessage(const Rig& rig, const Eigen::Quaterniond& wire_from_world) {
  json cameras = json::array();
  for (const Camera& c : rig.cameras) {
    // world_from_cam = [R^T | C]; in the wire's world: wire_from_world * world_from_cam.
    const Eigen::Quaterniond wire_from_cam =
        (wire_from_world * Eigen::Quaterniond(c.Rotation().transpose())).normalized();
    cameras.push_back({{"name", c.name},
                       {"width", c.width},
                       {"height", c.height},
                       {"fx", c.fx},
                       {"fy", c.fy},
                       {"cx", c.cx},
                       {"cy", c.cy},
                       {"position_m", Vec(wire_from_world * c.Centre())},
                       {"rotation", json::array({wire_from_cam.x(), wire_from_cam.y(),
                                                 wire_from_cam.z(), wire_from_cam.w()})}});
  }
  const json message = {{"type", "cameras"}, {"cameras", cameras}};
  return message.dump(-1, ' ', false, json::error_handler_t::replace);
}

std::string ViewerStatusMessage(const pb::Status& status, const ViewerCounters& counters) {
  json cameras = json::array();
  for (const pb::CameraStatus& c : status.cameras())
    cameras.push_back(
        {{"name", c.name()},
         {"active", c.active()},
         {"frames_received", c.frames_received()},
         {"frames_used", c.frames_used()},
         {"last_frame_age_ms", c.last_frame_age_ns() < 0 ? -1.0 : c.last_frame_age_ns() / 1e6}});
  const pb::PipelineStats& st = status.stats();
  const json message = {{"type", "status"},
                        {"uptime_s", status.uptime_ns() / 1e9},
                        {"fps_in", st.fps_in()},
                        {"fps_out", st.fps_out()},
                        {"latency_p50_ms", st.latency_p50_ns() / 1e6},
                        {"latency_p99_ms", st.latency_p99_ns() / 1e6},
                        {"cameras", cameras},
                        {"viewer",
                         {{"clients", counters.clients},
                          {"frames_sent", counters.frames_sent},
                          {"frames_dropped", counters.frames_dropped},
                          {"frames_over_rate", counters.frames_over_rate},
                          {"refused_connections", counters.refused_connections},
                          {"malformed_messages", counters.malformed_messages},
                          {"http_requests", counters.http_requests},
                          {"bad_requests", counters.bad_requests}}}};
  return message.dump(-1, ' ', false, json::error_handler_t::replace);
}

std::string ViewerPongMessage(int64_t id, int64_t server_time_ns) {
  return json{{"type", "pong"}, {"id", id}, {"server_time_ns", server_time_ns}}.dump();
}

std::string ViewerErrorMessage(const std::string& error) {
  return json{{"type", "error"}, {"error", error}}.dump(-1, ' ', false,
                                                        json::error_handler_t::replace);
}

void ViewerFrameEncoder::SetSkeleton(const pb::SkeletonDef& def) {
  Subject& s = subjects_[def.subject()];
  s.def = def;
  try {
    s.skeleton = SkeletonFromDef(def);
    s.valid = true;
  } catch (const InputError&) {
    s.valid = false;  // drawn without positions
  }
}

void ViewerFrameEncoder::RemoveSkeleton(const std::string& subject) { subjects_.erase(subject); }

const Vec3Vector& ViewerFrameEncoder::positions(const std::string& subject) const {
  const auto it = subjects_.find(subject);
  return it == subjects_.end() ? empty_ : it->second.world.position;
}

void ViewerFrameEncoder::Encode(const pb::Frame& frame, std::string* out) {
  out->clear();
  auto it = std::back_inserter(*out);
  fmt::format_to(it,
                 "{{\"type\":\"frame\",\"sequence\":{},\"frame_number\":{},\"capture_time_ns\":{},"
                 "\"publish_time_ns\":{},\"pipeline_latency_ms\":",
                 frame.sequence(), frame.frame_number(), frame.capture_time_ns(),
                 frame.publish_time_ns());
  AppendNumber(frame.latency().pipeline_ns() / 1e6, "{:.3f}", out);
  out->append(",\"subjects\":[");
  for (int i = 0; i < frame.subjects_size(); ++i) {
    const pb::SubjectPose& pose = frame.subjects(i);
    if (i > 0) out->push_back(',');
    out->append("{\"name\":");
    AppendString(pose.subject(), out);
    fmt::format_to(it, ",\"tracking\":\"{}\",\"views\":{},\"reprojection_error_px\":",
                   TrackingStateName(pose.tracking()), pose.views());
    AppendNumber(pose.reprojection_error_px(), "{:.3f}", out);
    const pb::Vec3& root = pose.root_translation_m();
    out->append(",\"root_m\":[");
    AppendNumber(root.x(), "{:.5f}", out);
    out->push_back(',');
    AppendNumber(root.y(), "{:.5f}", out);
    out->push_back(',');
    AppendNumber(root.z(), "{:.5f}", out);
    out->append("],\"translations_m\":[");
    for (int k = 0; k < pose.local_translations_m_size(); ++k) {
      const pb::Vec3& t = pose.local_translations_m(k);
      out->append(k > 0 ? ",[" : "[");
      AppendNumber(t.x(), "{:.5f}", out);
      out->push_back(',');
      AppendNumber(t.y(), "{:.5f}", out);
      out->push_back(',');
      AppendNumber(t.z(), "{:.5f}", out);
      out->push_back(']');
    }
    out->append("],\"rotations\":[");
    for (int j = 0; j < pose.local_rotations_size(); ++j) {
      const pb::Quat& q = pose.local_rotations(j);
      out->append(j > 0 ? ",[" : "[");
      AppendNumber(q.x(), "{:.6f}", out);
      out->push_back(',');
      AppendNumber(q.y(), "{:.6f}", out);
      out->push_back(',');
      AppendNumber(q.z(), "{:.6f}", out);
      out->push_back(',');
      AppendNumber(q.w(), "{:.6f}", out);
      out->push_back(']');
    }
    out->append("],\"positions_m\":[");
    const auto subject = subjects_.find(pose.subject());
    if (subject != subjects_.end() && subject->second.valid) {
      Subject& s = subject->second;
      if (LocalPoseFromWire(s.skeleton, s.def, pose, 1.0, &s.local)) {
        ForwardKinematics(s.skeleton, s.local, &s.world);
        for (size_t j = 0; j < s.world.position.size(); ++j) {
          const Eigen::Vector3d& p = s.world.position[j];
          out->append(j > 0 ? ",[" : "[");
          AppendNumber(p.x(), "{:.5f}", out);
          out->push_back(',');
          AppendNumber(p.y(), "{:.5f}", out);
          out->push_back(',');
          AppendNumber(p.z(), "{:.5f}", out);
          out->push_back(']');
        }
      } else {
        s.world.position.clear();
      }
    }
    out->append("],\"confidence\":[");
    for (int j = 0; j < pose.joint_confidence_size(); ++j) {
      if (j > 0) out->push_back(',');
      AppendNumber(pose.joint_confidence(j), "{:.3f}", out);
    }
    out->append("]}");
  }
  out->append("]}");
}

}  // namespace mocap
