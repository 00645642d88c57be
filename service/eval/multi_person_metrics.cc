#include "service/eval/multi_person_metrics.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <map>

#include "capture/assignment.h"
#include "ik/input_error.h"

namespace mocap {

double MeanKeypointDistanceM(const std::vector<Eigen::Vector3d>& a,
                             const std::vector<Eigen::Vector3d>& b) {
  const size_t n = std::min(a.size(), b.size());
  double sum = 0.0;
  int count = 0;
  for (size_t k = 0; k < n; ++k) {
    if (!a[k].allFinite() || !b[k].allFinite()) continue;
    sum += (a[k] - b[k]).norm();
    ++count;
  }
  return count > 0 ? sum / count : std::numeric_limits<double>::infinity();
}

namespace {

void CheckDistinctIds(const std::vector<SubjectSample>& subjects) {
  for (size_t i = 0; i < subjects.size(); ++i) {
    for (size_t j = i + 1; j < subjects.size(); ++j) MOCAP_CHECK(subjects[i].id != subjects[j].id);
  }
}

}  // namespace

MultiPersonMetrics EvaluateMultiPerson(const std::vector<MultiPersonFrame>& frames, double gate_m) {
  MultiPersonMetrics m;
  std::map<int, int> last_match;  // truth id -> output id at its last match
  double error_sum_m = 0.0;
  Eigen::MatrixXd cost;
  for (const MultiPersonFrame& frame : frames) {
    CheckDistinctIds(frame.truth);
    CheckDistinctIds(frame.output);
    const int T = static_cast<int>(frame.truth.size());
    const int O = static_cast<int>(frame.output.size());
    m.truth_frames += T;
    m.output_frames += O;
    if (T == 0 || O == 0) continue;
    cost.resize(T, O);
    for (int t = 0; t < T; ++t) {
      for (int o = 0; o < O; ++o)
        cost(t, o) = MeanKeypointDistanceM(frame.truth[t].keypoints_m, frame.output[o].keypoints_m);
    }
    const std::vector<int> match = SolveAssignment(cost, gate_m);
    for (int t = 0; t < T; ++t) {
      const int o = match[t];
      if (o < 0) continue;
      ++m.matched;
      error_sum_m += cost(t, o);
      const int output_id = frame.output[o].id;
      const auto [it, first] = last_match.emplace(frame.truth[t].id, output_id);
      if (!first && it->second != output_id) {
        ++m.id_switches;
        it->second = output_id;
      }
    }
  }
  const int64_t misses = m.truth_frames - m.matched;
  const int64_t false_positives = m.output_frames - m.matched;
  m.mpjpe_mm = m.matched > 0 ? 1000.0 * error_sum_m / static_cast<double>(m.matched)
                             : std::numeric_limits<double>::quiet_NaN();
  m.missed_pct = m.truth_frames > 0 ? 100.0 * misses / static_cast<double>(m.truth_frames) : 0.0;
  m.false_pct =
      m.output_frames > 0 ? 100.0 * false_positives / static_cast<double>(m.output_frames) : 0.0;
  m.mota = m.truth_frames > 0
               ? 1.0 - static_cast<double>(misses + false_positives + m.id_switches) /
                           static_cast<double>(m.truth_frames)
               : std::numeric_limits<double>::quiet_NaN();
  return m;
}

}  // namespace mocap
