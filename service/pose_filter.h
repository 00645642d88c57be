// The temporal filter stage: frame t goes in, frame t - lookahead comes out once it is ready.
// Channel values in the skeleton's BVH channel order (rotations in degrees, continuous from
// frame to frame as the IK writes them).
//
// Until the denoiser module is in the tree this runs the classical stand-ins named by
// filter.kind: one_euro (causal, every channel) or none (a pure delay of `lookahead` frames).
#pragma once

#include <cstdint>
#include <deque>
#include <memory>
#include <string>
#include <vector>

#include "ik/skeleton.h"
#include "service/config.h"

namespace mocap {

class PoseFilter {
 public:
  // Throws InputError naming the filter.* field when the settings cannot work.
  PoseFilter(const FilterConfig& config, const Skeleton& skeleton, double fps);
  ~PoseFilter();

  // Pushes the next frame (`valid` false when the IK had no solution: the last pose is held;
  // `reset` when tracking starts over, so nothing from before is blended in). Returns true
  // when a frame is ready: `out` (num_channels values) and *out_valid are written and
  // *out_index says which input it was (inputs count from 0; frames a reset discarded are
  // never emitted).
  bool Push(const double* channels, bool valid, bool reset, double* out, bool* out_valid,
            int64_t* out_index);
  // After the input ended: one of the frames still held back per call; false when none is.
  bool Flush(double* out, bool* out_valid, int64_t* out_index);
  int lookahead() const { return lookahead_; }
  // Frames pushed and not emitted yet (the newest ones).
  int waiting() const { return static_cast<int>(held_.size()); }
  const std::string& name() const { return name_; }

 private:
  struct Held {
    std::vector<double> values;
    bool valid = false;
    int64_t index = 0;
  };
  void Smooth(const double* in, bool valid, double* out);

  std::string name_;
  int num_channels_;
  int lookahead_;
  double dt_s_;
  double min_cutoff_hz_, beta_, d_cutoff_hz_;
  bool one_euro_;
  // One Euro state.
  std::vector<double> x_, dx_, last_valid_;
  bool started_ = false, have_valid_ = false;
  std::deque<Held> held_;
  std::vector<Held> spare_;
  int64_t next_index_ = 0;
};

}  // namespace mocap
