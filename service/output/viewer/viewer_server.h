// The live 3D viewer's server: HTTP for the page and its scripts (files of the web root, read
// once at Bind) and a WebSocket (/ws) on the same port streaming JSON messages
// (viewer_messages.h). One thread of its own runs the network (websocketpp on standalone asio,
// hidden here); the publisher hands it frames through OnFrame, which never blocks: the latest
// frame waits in one slot, and a client whose socket is more than two frames behind misses
// frames (counted) instead of queueing them. Subject changes (OnSkeleton, OnSubjectEvent,
// OnInfo) are never dropped and reach every client in the publisher's order.
//
//   ViewerServer viewer(config.viewer, [&] { return daemon.GetStatus(); });
//   viewer.SetInfo(info); viewer.SetSkeleton(def); viewer.SetCameras(rig, wire_from_world);
//   viewer.Bind();   // throws InputError naming viewer.listen / viewer.web_root
//   viewer.Start();  publisher.SetFrameTap(&viewer);  ...  viewer.Stop();
#pragma once

#include <Eigen/Geometry>
#include <functional>
#include <memory>
#include <string>

#include "capture/calibration.h"
#include "mocap.pb.h"
#include "service/config.h"
#include "service/output/frame_tap.h"
#include "service/output/viewer/viewer_messages.h"

namespace mocap {

class ViewerServer : public FrameTap {
 public:
  // `status` is called on the viewer's thread once a second while clients are connected (the
  // per-camera and pipeline figures the page shows).
  ViewerServer(const ViewerConfig& config, std::function<pb::Status()> status);
  ~ViewerServer() override;
  ViewerServer(const ViewerServer&) = delete;
  ViewerServer& operator=(const ViewerServer&) = delete;

  void SetInfo(const pb::ServerInfo& info);
  void SetSkeleton(const pb::SkeletonDef& def);
  void SetCameras(const Rig& rig, const Eigen::Quaterniond& wire_from_world);

  // Reads the web root and listens on viewer.listen; InputError naming the field otherwise.
  void Bind();
  // The port listened on (viewer.listen's, or the one the system chose for port 0).
  int port() const;
  // http://HOST:PORT/
  std::string url() const;

  void Start();
  // Closes every connection and joins the thread. Idempotent.
  void Stop();

  // Publisher thread. Copies the frame into the hand-over slot and wakes the viewer's thread.
  void OnFrame(const pb::Frame& frame) override;
  // Publisher thread: a subject's new definition, a subject that came or went, the server's
  // info when its subjects changed. Queued behind any frame still waiting (never dropped), then
  // sent to every client as "skeleton", "subject" and "info" messages; they also update what a
  // client that connects later is sent first (a lost subject's skeleton is no longer in it).
  void OnSkeleton(const pb::SkeletonDef& def) override;
  void OnSubjectEvent(const pb::SubjectEvent& event) override;
  void OnInfo(const pb::ServerInfo& info) override;

  ViewerCounters counters() const;

 private:
  class Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace mocap
