// The temporal filter stage behind one interface: frame t goes in, frame t - lookahead comes
// out once it is ready. Channel values in the skeleton's BVH channel order (rotations in
// degrees, continuous from frame to frame as the IK writes them).
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "ik/skeleton.h"
#include "service/config.h"

namespace mocap {

class PoseFilter {
 public:
  virtual ~PoseFilter() = default;
  // Pushes one frame; `valid` false when the IK had no solution (channels then hold the last
  // pose). Returns true and fills `out` / *out_valid when the frame `lookahead()` frames back
  // is ready. `out` holds num_channels values.
  virtual bool Push(const double* channels, bool valid, double* out, bool* out_valid) = 0;
  // After the input ended: emits one of the frames still held back per call; false when none.
  virtual bool Flush(double* out, bool* out_valid) = 0;
  virtual int lookahead() const = 0;
  // Tracking was lost: forget the history.
  virtual void Reset() = 0;
  virtual std::string name() const = 0;
};

// The filter named by config.kind for `skeleton`, at `fps`. Throws InputError naming the
// filter.* field when it cannot be built (e.g. a model that does not load).
std::unique_ptr<PoseFilter> MakePoseFilter(const FilterConfig& config, const Skeleton& skeleton,
                                           double fps);

}  // namespace mocap
