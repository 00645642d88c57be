// The median of a scratch buffer, found in place (the triangulator's view distances, the
// people tracker's body centre, the IK's outlier test).
#pragma once

#include <algorithm>
#include <cstddef>
#include <vector>

namespace mocap {

// The median of `values`, the upper middle one of an even count; reorders them. O(n).
// `values` must not be empty.
inline double MedianInPlace(std::vector<double>* values) {
  const auto mid = values->begin() + static_cast<std::ptrdiff_t>(values->size() / 2);
  std::nth_element(values->begin(), mid, values->end());
  return *mid;
}

}  // namespace mocap
