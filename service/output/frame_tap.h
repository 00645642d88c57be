// Something that watches what the publisher sends (the viewer). Called on the publisher thread
// right after each message goes out, in the order of the wire: a frame's subject changes
// (OnSkeleton for each new or changed definition, OnSubjectEvent for each event, OnInfo when
// ServerInfo.subjects changed), then OnFrame. Every call must return at once, never block or
// wait. Definitions given to Publisher::SetSkeleton at start-up do not come through here.
#pragma once

#include "mocap.pb.h"

namespace mocap {

class FrameTap {
 public:
  virtual ~FrameTap() = default;
  virtual void OnFrame(const pb::Frame& frame) = 0;
  virtual void OnSkeleton(const pb::SkeletonDef& /*def*/) {}
  virtual void OnSubjectEvent(const pb::SubjectEvent& /*event*/) {}
  virtual void OnInfo(const pb::ServerInfo& /*info*/) {}
};

}  // namespace mocap
