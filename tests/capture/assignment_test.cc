#include "capture/assignment.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <limits>
#include <numeric>
#include <random>

namespace mocap {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();

// The cheapest assignment by trying every permutation of the columns (square, small n).
double BruteForceCost(const Eigen::MatrixXd& cost) {
  std::vector<int> perm(cost.cols());
  std::iota(perm.begin(), perm.end(), 0);
  double best = kInf;
  do {
    double sum = 0;
    for (int i = 0; i < cost.rows(); ++i) sum += cost(i, perm[i]);
    best = std::min(best, sum);
  } while (std::next_permutation(perm.begin(), perm.end()));
  return best;
}

TEST(SolveAssignment, MatchesBruteForceOnRandomSquareMatrices) {
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(0.0, 10.0);
  for (int trial = 0; trial < 200; ++trial) {
    const int n = 1 + trial % 6;
    Eigen::MatrixXd cost(n, n);
    for (int i = 0; i < n; ++i)
      for (int j = 0; j < n; ++j) cost(i, j) = u(rng);
    const std::vector<int> a = SolveAssignment(cost);
    double sum = 0;
    std::vector<int> seen(n, 0);
    for (int i = 0; i < n; ++i) {
      ASSERT_GE(a[i], 0);
      ++seen[a[i]];
      sum += cost(i, a[i]);
    }
    EXPECT_EQ(*std::max_element(seen.begin(), seen.end()), 1);
    EXPECT_NEAR(sum, BruteForceCost(cost), 1e-9) << "trial " << trial;
  }
}

TEST(SolveAssignment, TheGateLeavesAPairUnassignedRatherThanForceIt) {
  // Row 1 is near nothing: with a gate of 5 it stays unassigned, and row 0 keeps its best.
  Eigen::MatrixXd cost(2, 2);
  cost << 1, 2,  //
      50, 60;
  EXPECT_EQ(SolveAssignment(cost, 5.0), (std::vector<int>{0, -1}));
  // Without a gate both rows are assigned.
  EXPECT_EQ(SolveAssignment(cost), (std::vector<int>{1, 0}));
}

TEST(SolveAssignment, PrefersTwoCheapPairsToOneCheaperPairAndAGap) {
  // Greedy would take (0, 0) at 1 and leave row 1 without a column within the gate.
  Eigen::MatrixXd cost(2, 2);
  cost << 1, 2,  //
      3, 9;
  EXPECT_EQ(SolveAssignment(cost, 5.0), (std::vector<int>{1, 0}));
}

TEST(SolveAssignment, RectangularAndInfiniteCosts) {
  Eigen::MatrixXd wide(2, 4);
  wide << 5, kInf, 1, 7,  //
      kInf, 2, 0.5, kInf;
  EXPECT_EQ(SolveAssignment(wide), (std::vector<int>{2, 1}));
  Eigen::MatrixXd tall(3, 1);
  tall << 4, 1, 3;
  EXPECT_EQ(SolveAssignment(tall), (std::vector<int>{-1, 0, -1}));
  Eigen::MatrixXd none(2, 2);
  none << kInf, kInf, kInf, kInf;
  EXPECT_EQ(SolveAssignment(none), (std::vector<int>{-1, -1}));
  EXPECT_TRUE(SolveAssignment(Eigen::MatrixXd(0, 3)).empty());
  EXPECT_EQ(SolveAssignment(Eigen::MatrixXd(2, 0)), (std::vector<int>{-1, -1}));
}

}  // namespace
}  // namespace mocap
