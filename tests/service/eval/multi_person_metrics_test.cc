#include "service/eval/multi_person_metrics.h"

#include <gtest/gtest.h>

#include <cmath>

namespace mocap {
namespace {

// A person of three keypoints around (x, 1, 0).
SubjectSample At(int id, double x) {
  SubjectSample s;
  s.id = id;
  s.keypoints_m = {{x, 1.0, 0.0}, {x, 1.5, 0.1}, {x + 0.2, 0.5, 0.0}};
  return s;
}

TEST(MultiPersonMetrics, MatchedPairsGiveTheMeanKeypointError) {
  std::vector<MultiPersonFrame> frames(4);
  for (MultiPersonFrame& f : frames) {
    f.truth = {At(0, 0.0), At(1, 2.0)};
    f.output = {At(7, 2.01), At(3, 0.03)};  // any order, any ids
  }
  const MultiPersonMetrics m = EvaluateMultiPerson(frames);
  EXPECT_EQ(m.matched, 8);
  EXPECT_EQ(m.truth_frames, 8);
  EXPECT_EQ(m.output_frames, 8);
  EXPECT_NEAR(m.mpjpe_mm, 20.0, 1e-9);  // (10 + 30) / 2
  EXPECT_EQ(m.id_switches, 0);
  EXPECT_EQ(m.missed_pct, 0.0);
  EXPECT_EQ(m.false_pct, 0.0);
  EXPECT_EQ(m.mota, 1.0);
}

TEST(MultiPersonMetrics, AnIdentitySwapCountsOncePerTruthSubject) {
  std::vector<MultiPersonFrame> frames(10);
  for (int i = 0; i < 10; ++i) {
    frames[i].truth = {At(0, 0.0), At(1, 2.0)};
    // From frame 5 the output's ids are exchanged (and stay so).
    frames[i].output = {At(i < 5 ? 1 : 2, 0.0), At(i < 5 ? 2 : 1, 2.0)};
  }
  const MultiPersonMetrics m = EvaluateMultiPerson(frames);
  EXPECT_EQ(m.id_switches, 2);
  EXPECT_EQ(m.matched, 20);
  EXPECT_NEAR(m.mota, 1.0 - 2.0 / 20.0, 1e-12);
  EXPECT_NEAR(m.mpjpe_mm, 0.0, 1e-9);
}

TEST(MultiPersonMetrics, ASubjectBackUnderItsIdAfterAGapIsNoSwitch) {
  std::vector<MultiPersonFrame> frames(6);
  for (int i = 0; i < 6; ++i) {
    frames[i].truth = {At(0, 0.0)};
    if (i < 2 || i > 3) frames[i].output = {At(5, 0.0)};  // lost for two frames
  }
  const MultiPersonMetrics m = EvaluateMultiPerson(frames);
  EXPECT_EQ(m.id_switches, 0);
  EXPECT_EQ(m.matched, 4);
  EXPECT_NEAR(m.missed_pct, 100.0 * 2 / 6, 1e-9);
  EXPECT_NEAR(m.mota, 1.0 - 2.0 / 6.0, 1e-12);
  // Back under another id: one switch.
  frames[5].output[0].id = 6;
  frames[4].output[0].id = 6;
  EXPECT_EQ(EvaluateMultiPerson(frames).id_switches, 1);
}

TEST(MultiPersonMetrics, AMissAndAFalsePositive) {
  std::vector<MultiPersonFrame> frames(4);
  for (MultiPersonFrame& f : frames) {
    f.truth = {At(0, 0.0), At(1, 2.0)};
    f.output = {At(1, 0.0), At(2, 2.0)};
  }
  frames[1].output.pop_back();             // truth 1 missed once
  frames[2].output.push_back(At(9, 5.0));  // nobody at x = 5
  const MultiPersonMetrics m = EvaluateMultiPerson(frames);
  EXPECT_EQ(m.truth_frames, 8);
  EXPECT_EQ(m.output_frames, 8);
  EXPECT_EQ(m.matched, 7);
  EXPECT_NEAR(m.missed_pct, 100.0 / 8, 1e-9);
  EXPECT_NEAR(m.false_pct, 100.0 / 8, 1e-9);
  EXPECT_NEAR(m.mota, 1.0 - 2.0 / 8.0, 1e-12);
  EXPECT_EQ(m.id_switches, 0);
}

TEST(MultiPersonMetrics, PairsBeyondTheGateAreAMissAndAFalsePositive) {
  std::vector<MultiPersonFrame> frames(1);
  frames[0].truth = {At(0, 0.0)};
  frames[0].output = {At(1, 0.6)};
  MultiPersonMetrics m = EvaluateMultiPerson(frames);
  EXPECT_EQ(m.matched, 0);
  EXPECT_EQ(m.missed_pct, 100.0);
  EXPECT_EQ(m.false_pct, 100.0);
  EXPECT_TRUE(std::isnan(m.mpjpe_mm));
  EXPECT_EQ(m.mota, -1.0);
  // A wider gate takes it, and 0.4 m is inside the default one.
  EXPECT_EQ(EvaluateMultiPerson(frames, 0.7).matched, 1);
  frames[0].output = {At(1, 0.4)};
  m = EvaluateMultiPerson(frames);
  EXPECT_EQ(m.matched, 1);
  EXPECT_NEAR(m.mpjpe_mm, 400.0, 1e-9);
}

TEST(MultiPersonMetrics, TheAssignmentIsTheBestOverallNotTheNearestFirst) {
  // Nearest first would pair truth 0 with output 1 (0.10 m) and leave truth 1 with output 2
  // (0.45 m); the best assignment pairs 0-2 (0.20 m) and 1-1 (0.15 m).
  std::vector<MultiPersonFrame> frames(1);
  frames[0].truth = {At(0, 0.0), At(1, 0.25)};
  frames[0].output = {At(1, 0.1), At(2, -0.2)};
  const MultiPersonMetrics m = EvaluateMultiPerson(frames);
  EXPECT_EQ(m.matched, 2);
  EXPECT_NEAR(m.mpjpe_mm, 175.0, 1e-9);
}

TEST(MultiPersonMetrics, OnlyKeypointsPresentInBothCount) {
  std::vector<MultiPersonFrame> frames(1);
  frames[0].truth = {At(0, 0.0)};
  SubjectSample out = At(1, 0.0);
  out.keypoints_m[0].x() = NAN;  // missing
  out.keypoints_m[1] += Eigen::Vector3d(0.03, 0, 0);
  out.keypoints_m[2] += Eigen::Vector3d(0.01, 0, 0);
  frames[0].output = {out};
  EXPECT_NEAR(EvaluateMultiPerson(frames).mpjpe_mm, 20.0, 1e-9);
  // Nothing in common: no match.
  for (Eigen::Vector3d& k : frames[0].output[0].keypoints_m) k.setConstant(NAN);
  const MultiPersonMetrics m = EvaluateMultiPerson(frames);
  EXPECT_EQ(m.matched, 0);
  EXPECT_EQ(m.missed_pct, 100.0);
}

TEST(MultiPersonMetrics, NoFramesNoTruth) {
  MultiPersonMetrics m = EvaluateMultiPerson({});
  EXPECT_EQ(m.truth_frames, 0);
  EXPECT_EQ(m.missed_pct, 0.0);
  EXPECT_TRUE(std::isnan(m.mota));
  std::vector<MultiPersonFrame> frames(1);
  frames[0].output = {At(1, 0.0)};
  m = EvaluateMultiPerson(frames);
  EXPECT_EQ(m.false_pct, 100.0);
  EXPECT_EQ(m.output_frames, 1);
}

}  // namespace
}  // namespace mocap
