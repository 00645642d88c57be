// Multi-person accuracy against ground truth, CLEAR-MOT style (Bernardin and Stiefelhagen
// 2008), for `mocap eval-pipeline --subjects N`. Pure: frames in, figures out; no rig, no
// pipeline.
//
// Per frame, the truth subjects and the output subjects are matched by minimum-cost
// assignment (capture/assignment.h, the Hungarian method): the cost of a pair is the mean
// distance of the keypoints present (finite) in both, and a pair above `gate_m` (or with no
// keypoint in common) is never matched. Then:
//  - mpjpe_mm: mean over the matched pairs of that pair's cost, in millimetres (NaN without
//    any match);
//  - id_switches: a truth subject matched to another output id than at its last match (the
//    frames in between, matched or not, do not matter);
//  - missed_pct: truth subject-frames left unmatched, % of truth_frames (0 without truth);
//  - false_pct: output subject-frames left unmatched, % of output_frames (0 without output);
//  - mota = 1 - (misses + false positives + id switches) / truth_frames (NaN without truth).
#pragma once

#include <Eigen/Core>
#include <cstdint>
#include <vector>

namespace mocap {

struct SubjectSample {
  int id = 0;                                // truth: the performer; output: the subject id
  std::vector<Eigen::Vector3d> keypoints_m;  // layout order; NaN = missing keypoint
};

struct MultiPersonFrame {
  std::vector<SubjectSample> truth;   // the observable ground-truth subjects this frame
  std::vector<SubjectSample> output;  // what the pipeline output
};

struct MultiPersonMetrics {
  double mpjpe_mm = 0.0;
  int64_t matched = 0;        // matched subject-frames
  int64_t truth_frames = 0;   // truth subject-frames
  int64_t output_frames = 0;  // output subject-frames
  int id_switches = 0;
  double missed_pct = 0.0;
  double false_pct = 0.0;
  double mota = 0.0;
};

// Ids must be distinct within a frame's truth and within its output (a programmer error
// otherwise). Keypoints are compared by index, up to the shorter of the two lists.
MultiPersonMetrics EvaluateMultiPerson(const std::vector<MultiPersonFrame>& frames,
                                       double gate_m = 0.5);

// The cost EvaluateMultiPerson matches by: the mean distance (metres) of the keypoints
// present in both, +infinity when none is.
double MeanKeypointDistanceM(const std::vector<Eigen::Vector3d>& a,
                             const std::vector<Eigen::Vector3d>& b);

}  // namespace mocap
