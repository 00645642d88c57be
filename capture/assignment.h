// Minimum-cost assignment between the rows and the columns of a cost matrix (the Hungarian
// method, in the shortest-augmenting-path form of Jonker and Volgenant: O(n^3) for n = the
// larger side). Rectangular matrices are padded; a pair whose cost is above `max_cost` (a
// gate) is never assigned, so every row may stay unassigned. Used to match detections with
// tracked people, and evaluated subjects with ground truth.
#pragma once

#include <Eigen/Core>
#include <limits>
#include <vector>

namespace mocap {

// Per row: its column, or -1 when it is unassigned (no column within the gate, or more rows
// than columns). Minimises the sum of the assigned costs plus `max_cost` per row left unassigned (of
// the smaller side), so a pair is assigned only where that beats leaving both unassigned.
// Costs must be finite or +infinity (never assigned); NaN is a programmer error.
std::vector<int> SolveAssignment(const Eigen::MatrixXd& cost,
                                 double max_cost = std::numeric_limits<double>::infinity());

}  // namespace mocap
