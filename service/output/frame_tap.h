// Something that watches the frames the publisher sends (the viewer). Called on the publisher
// thread right after each frame goes out: it must return at once, never block or wait.
#pragma once

#include "mocap.pb.h"

namespace mocap {

class FrameTap {
 public:
  virtual ~FrameTap() = default;
  virtual void OnFrame(const pb::Frame& frame) = 0;
};

}  // namespace mocap
