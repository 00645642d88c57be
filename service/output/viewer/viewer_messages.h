// The viewer's server -> client messages: JSON text, one object per WebSocket message, every
// one with a "type" (docs/protocol.md, "Viewer WebSocket"). Lengths in metres, the wire's
// world (right-handed, Y up), quaternions [x, y, z, w], times in ns on the server's clock.
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "capture/calibration.h"
#include "ik/fk.h"
#include "ik/skeleton.h"
#include "mocap.pb.h"

namespace mocap {

struct ViewerCounters {
  uint64_t clients = 0;              // WebSocket clients connected now
  uint64_t frames_sent = 0;          // frame messages sent, over all clients
  uint64_t frames_dropped = 0;       // frames a client missed because it was behind
  uint64_t frames_over_rate = 0;     // frames not sent: less than 1 / viewer.max_fps after the last
  uint64_t refused_connections = 0;  // WebSocket clients refused (viewer.max_clients reached)
  uint64_t malformed_messages = 0;   // client messages refused (not JSON, unknown, too long...)
  uint64_t http_requests = 0;        // HTTP requests served or refused
  uint64_t bad_requests = 0;         // HTTP requests refused (malformed, not GET, no such file)
};

// {"type":"info", "protocol_version", "instance_id" (16 hex digits), "frame_rate_hz", "source",
//  "filter", "lookahead_frames", "subjects", "coordinate_system": {"up":"y","handedness":"right",
//  "unit_m":1}}
std::string ViewerInfoMessage(const pb::ServerInfo& info);
// {"type":"skeleton", "subject", "revision", "joints": [{"name", "parent", "offset_m": [x,y,z],
//  "end_site", "translating", "humanoid_bone"}, ...]} in depth-first order (a parent before its
//  children); "translating": the joint's translation is animated (the frame's translations_m),
//  not its offset.
std::string ViewerSkeletonMessage(const pb::SkeletonDef& def);
// {"type":"subject", "subject", "event" ("appeared", "lost"), "frame_number"}: a tracked subject
//  came (its skeleton message went before) or went (no frame carries it any more).
std::string ViewerSubjectMessage(const pb::SubjectEvent& event);
// {"type":"cameras", "cameras": [{"name", "width", "height", "fx", "fy", "cx", "cy",
//  "position_m": [x,y,z], "rotation": [x,y,z,w]}]}: world_from_camera in the wire's world
//  (OpenCV camera axes: +Z forward, +Y down in the image).
std::string ViewerCamerasMessage(const Rig& rig, const Eigen::Quaterniond& wire_from_world);
// {"type":"status", "uptime_s", "fps_in", "fps_out", "latency_p50_ms", "latency_p99_ms",
//  "cameras": [{"name", "active", "frames_received", "frames_used", "last_frame_age_ms"}],
//  "viewer": {counters}}
std::string ViewerStatusMessage(const pb::Status& status, const ViewerCounters& counters);
// {"type":"pong", "id", "server_time_ns"}
std::string ViewerPongMessage(int64_t id, int64_t server_time_ns);
// {"type":"error", "error"}
std::string ViewerErrorMessage(const std::string& error);

// Frames as the viewer sends them: the wire's Frame plus each joint's world position, from
// forward kinematics on the subject's SkeletonDef (so a page or an engine draws it without
// its own FK). Buffers are reused: no allocation per frame once warm.
class ViewerFrameEncoder {
 public:
  // Adds or replaces a subject's definition.
  void SetSkeleton(const pb::SkeletonDef& def);
  // Forgets a subject's definition (a lost subject); its poses get "positions_m": [] again.
  void RemoveSkeleton(const std::string& subject);

  // {"type":"frame", "sequence", "frame_number", "capture_time_ns", "publish_time_ns",
  //  "pipeline_latency_ms", "subjects": [{"name", "tracking" ("ok", "degraded", "lost",
  //  "initializing", "unknown"), "views", "reprojection_error_px", "root_m": [x,y,z],
  //  "translations_m": [[x,y,z] per translating joint, in the skeleton's order],
  //  "rotations": [[x,y,z,w], ...], "positions_m": [[x,y,z], ...], "confidence": [...]}]}.
  // A subject without a definition, or whose pose does not fit it, has "positions_m": [].
  // Writes into *out (its capacity is kept).
  void Encode(const pb::Frame& frame, std::string* out);

  // The world positions Encode computed last for `subject` (empty when none).
  const Vec3Vector& positions(const std::string& subject) const;

 private:
  struct Subject {
    pb::SkeletonDef def;
    Skeleton skeleton;
    bool valid = false;
    LocalPose local;
    WorldPose world;
  };
  std::map<std::string, Subject, std::less<>> subjects_;
  Vec3Vector empty_;
};

}  // namespace mocap
