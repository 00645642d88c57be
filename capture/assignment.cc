#include "capture/assignment.h"

#include <algorithm>
#include <cmath>

#include "ik/input_error.h"

namespace mocap {

std::vector<int> SolveAssignment(const Eigen::MatrixXd& cost, double max_cost) {
  const int rows = static_cast<int>(cost.rows());
  const int cols = static_cast<int>(cost.cols());
  std::vector<int> row_to_col(rows, -1);
  if (rows == 0 || cols == 0) return row_to_col;
  // Square problem of side n = rows + cols: row i may take a real column j (cost, or the
  // gate where the cost exceeds it) or its own "unassigned" column cols + i (cost max_cost);
  // the padding rows take whatever columns are left over (real or dummy) at no cost. So a pair
  // is kept only when it costs less than leaving it. An infinite gate makes the dummies cost a large finite
  // value instead, so every row that can be assigned is.
  double finite_max = 0;
  for (int i = 0; i < rows; ++i)
    for (int j = 0; j < cols; ++j) {
      MOCAP_CHECK(!std::isnan(cost(i, j)));
      if (std::isfinite(cost(i, j))) finite_max = std::max(finite_max, std::abs(cost(i, j)));
    }
  const double leave = std::isfinite(max_cost) ? max_cost : 4.0 * (finite_max + 1.0) * (rows + 1);
  const double never = 16.0 * (std::abs(leave) + finite_max + 1.0) * (rows + cols);
  const int n = rows + cols;
  auto at = [&](int i, int j) -> double {
    if (i < rows) {
      if (j < cols) {
        const double c = cost(i, j);
        return std::isfinite(c) && c <= leave ? c : never;
      }
      return j - cols == i ? leave : never;
    }
    return 0.0;
  };
  // Shortest augmenting paths with potentials u (rows), v (columns); 1-based as in the
  // classic formulation, column 0 a sentinel.
  std::vector<double> u(n + 1, 0.0), v(n + 1, 0.0), min_to(n + 1);
  std::vector<int> col_row(n + 1, 0), way(n + 1, 0);
  std::vector<char> used(n + 1);
  for (int i = 1; i <= n; ++i) {
    col_row[0] = i;
    int j0 = 0;
    std::fill(min_to.begin(), min_to.end(), std::numeric_limits<double>::infinity());
    std::fill(used.begin(), used.end(), 0);
    do {
      used[j0] = 1;
      const int i0 = col_row[j0];
      double delta = std::numeric_limits<double>::infinity();
      int j1 = 0;
      for (int j = 1; j <= n; ++j) {
        if (used[j]) continue;
        const double reduced = at(i0 - 1, j - 1) - u[i0] - v[j];
        if (reduced < min_to[j]) {
          min_to[j] = reduced;
          way[j] = j0;
        }
        if (min_to[j] < delta) {
          delta = min_to[j];
          j1 = j;
        }
      }
      for (int j = 0; j <= n; ++j) {
        if (used[j]) {
          u[col_row[j]] += delta;
          v[j] -= delta;
        } else {
          min_to[j] -= delta;
        }
      }
      j0 = j1;
    } while (col_row[j0] != 0);
    do {
      const int j1 = way[j0];
      col_row[j0] = col_row[j1];
      j0 = j1;
    } while (j0 != 0);
  }
  for (int j = 1; j <= cols; ++j) {
    const int i = col_row[j] - 1;
    if (i >= 0 && i < rows && std::isfinite(cost(i, j - 1)) && cost(i, j - 1) <= leave)
      row_to_col[i] = j - 1;
  }
  return row_to_col;
}

}  // namespace mocap
