#include "capture/people_tracker.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <tuple>

#include "capture/assignment.h"
#include "ik/input_error.h"
#include "ik/median.h"

namespace mocap {
namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
// Keypoints a detection must share with a pose or another detection to be compared at all.
constexpr int kMinCompared = 4;
// A track unseen for longer is predicted where this many frames of its velocity take it: a
// person who stopped while hidden is not sent off across the volume.
constexpr int kMaxPredictedFrames = 3;
// No keypoint of a person lies farther from the median of its keypoints (a raised hand of a
// tall performer is about 1.2 m from the hips).
constexpr double kBodyRadiusM = 1.5;
// No two hips lie farther apart (a detector puts a large body's about 0.35 m apart): of two
// that do, the one farther from the median of the keypoints is where something else's rays met.
constexpr double kMaxHipWidthM = 0.6;
// A person hides a place in a view when they stand in front of it, give or take this much
// (a body's depth, and the noise of two centres).
constexpr double kOccluderSlackM = 0.3;

// An image box (min x, min y, max x, max y) that holds nothing yet, and one grown to hold a
// point.
Eigen::Vector4d EmptyBox() { return Eigen::Vector4d(kInf, kInf, -kInf, -kInf); }
void GrowBox(double x, double y, Eigen::Vector4d* box) {
  *box = Eigen::Vector4d(std::min((*box)[0], x), std::min((*box)[1], y), std::max((*box)[2], x),
                         std::max((*box)[3], y));
}

}  // namespace

void PeopleTrackerConfig::Check() const {
  auto fail = [](const std::string& field, const std::string& why) {
    throw InputError("tracking", "tracking." + field + " " + why);
  };
  if (max_subjects < 1 || max_subjects > 64) fail("max_subjects", "must be in 1..64");
  if (confirm_frames < 1) fail("confirm_frames", "must be at least 1");
  if (confirm_views != 0 && confirm_views < 2)
    fail("confirm_views", "must be 0 (never at once) or at least 2");
  if (tentative_max_misses < 0) fail("tentative_max_misses", "must not be negative");
  if (drop_frames < 1) fail("drop_frames", "must be at least 1");
  if (!(reacquire_s >= 0)) fail("reacquire_s", "must not be negative");
  if (!(reacquire_radius_m >= 0)) fail("reacquire_radius_m", "must not be negative");
  if (min_views < 2) fail("min_views", "must be at least 2 (one camera cannot place a person)");
  if (min_keypoints < 3) fail("min_keypoints", "must be at least 3");
  if (!(gate_m > 0)) fail("gate_m", "must be positive");
  if (!(gate_growth_m >= 0)) fail("gate_growth_m", "must not be negative");
  if (!(pair_gate_m > 0)) fail("pair_gate_m", "must be positive");
  if (!(duplicate_radius_m >= 0)) fail("duplicate_radius_m", "must not be negative");
  if (!(empty_view_share > 0 && empty_view_share <= 1))
    fail("empty_view_share", "must be in (0, 1] (1: only a person every looking view sees empty is a phantom)");
}

PeopleTracker::PeopleTracker(Triangulator* triangulator, double fps,
                             const PeopleTrackerConfig& config)
    : triangulator_(triangulator), fps_(fps), config_(config) {
  MOCAP_CHECK(triangulator_ != nullptr && fps > 0);
  config_.Check();
  const KeypointLayout& layout = triangulator_->layout();
  left_hip_ = layout.Find("left_hip");
  right_hip_ = layout.Find("right_hip");
  candidate_.layout = &layout;
}

Eigen::Vector3d PeopleTracker::Centre(const KeypointFrame3D& pose) const {
  Eigen::Vector3d centre = Eigen::Vector3d::Constant(kInf);
  Centre(pose, &centre);
  return centre;
}

Eigen::Vector3d PeopleTracker::Predicted(const Track& track) const {
  return track.centre + track.velocity * std::min(track.missed + 1, kMaxPredictedFrames);
}

bool PeopleTracker::Centre(const KeypointFrame3D& pose, Eigen::Vector3d* centre) const {
  if (left_hip_ >= 0 && right_hip_ >= 0 && pose.keypoints[left_hip_].valid() &&
      pose.keypoints[right_hip_].valid()) {
    *centre =
        0.5 * (pose.keypoints[left_hip_].position_m + pose.keypoints[right_hip_].position_m);
    return true;
  }
  Eigen::Vector3d sum = Eigen::Vector3d::Zero();
  int n = 0;
  for (const Keypoint3D& k : pose.keypoints) {
    if (!k.valid()) continue;
    sum += k.position_m;
    ++n;
  }
  if (n == 0) return false;
  *centre = sum / n;
  return true;
}

void PeopleTracker::Update(const FrameSet& set) {
  ++stats_.frames;
  appeared_.clear();
  lost_.clear();
  triangulator_->Prepare(set);
  const int cameras = set.num_cameras();
  taken_.resize(cameras);
  for (int c = 0; c < cameras; ++c) taken_[c].assign(set.present[c] ? set.views[c].num_people : 0, -1);
  boxes_.resize(cameras);
  for (int c = 0; c < cameras; ++c) {
    boxes_[c].resize(taken_[c].size());
    for (size_t p = 0; p < taken_[c].size(); ++p) {
      Eigen::Vector4d box = EmptyBox();
      for (const Keypoint2D& k : set.views[c].person(static_cast<int>(p)))
        if (k.detected()) GrowBox(k.x, k.y, &box);
      boxes_[c][p] = box;
    }
  }
  for (Track& t : tracks_) {
    t.seen = false;
    t.views = 0;
  }
  new_tracks_.clear();
  AssociateTracks(set);
  ProposeCandidates(set);
  UpdateTracks();
  FillOutput();
  ++frame_index_;
}

int PeopleTracker::EmptyViews(const FrameSet& set, const KeypointFrame3D& pose,
                              const std::vector<int>& person) {
  points_.clear();
  for (const Keypoint3D& k : pose.keypoints)
    if (k.valid()) points_.push_back(k.position_m);
  if (points_.empty()) return 0;
  const Eigen::Vector3d centre = Centre(pose);
  const Eigen::Vector3d place = centre.allFinite() ? centre : points_.front();
  pixels_.resize(points_.size());
  int empty = 0;
  for (int c = 0; c < set.num_cameras(); ++c) {
    if (!set.present[c] || person[c] >= 0) continue;
    const Camera& camera = triangulator_->rig().cameras[c];
    ProjectPoints(camera, points_, pixels_);
    Eigen::Vector4d box = EmptyBox();
    size_t inside = 0;
    for (const Eigen::Vector2d& px : pixels_) {
      if (!px.allFinite() || !camera.InImage(px.x(), px.y())) continue;
      ++inside;
      GrowBox(px.x(), px.y(), &box);
    }
    if (2 * inside < points_.size()) continue;  // the camera does not look at it
    const double area = std::max(box[2] - box[0], 1.0) * std::max(box[3] - box[1], 1.0);
    const Eigen::Vector3d axis = camera.Rotation().row(2).transpose();
    auto depth = [&](const Eigen::Vector3d& x) { return axis.dot(x) + camera.translation_m.z(); };
    const double place_depth = depth(place);
    bool covered = false;
    for (size_t p = 0; p < boxes_[c].size(); ++p) {
      const Eigen::Vector4d& d = boxes_[c][p];
      const double w = std::min(box[2], d[2]) - std::max(box[0], d[0]);
      const double h = std::min(box[3], d[3]) - std::max(box[1], d[1]);
      if (!(w > 0 && h > 0 && w * h >= 0.5 * area)) continue;
      // Someone hides the place only from in front of it. The detection of a track (its
      // place known) that stands behind it would have been hidden by whoever is there.
      const int t = taken_[c][p];
      if (t >= 0 && t < static_cast<int>(tracks_.size())) {
        const Track& other = tracks_[t];
        const Eigen::Vector3d at = other.seen ? Centre(other.current) : Predicted(other);
        if (at.allFinite() && depth(at) > place_depth + kOccluderSlackM) continue;
      }
      covered = true;
      break;
    }
    empty += !covered;
  }
  return empty;
}

void PeopleTracker::DropStrayKeypoints(const KeypointFrame3D* predicted, double jump_m,
                                       KeypointFrame3D* pose) {
  auto drop = [](Keypoint3D& k) { k = Keypoint3D(); };
  if (predicted) {
    for (size_t k = 0; k < pose->keypoints.size(); ++k) {
      const Keypoint3D& p = predicted->keypoints[k];
      Keypoint3D& x = pose->keypoints[k];
      if (x.valid() && p.valid() && (x.position_m - p.position_m).norm() > jump_m) drop(x);
    }
  }
  Eigen::Vector3d median;
  for (int axis = 0; axis < 3; ++axis) {
    scratch_.clear();
    for (const Keypoint3D& k : pose->keypoints)
      if (k.valid()) scratch_.push_back(k.position_m[axis]);
    if (scratch_.empty()) return;
    median[axis] = MedianInPlace(&scratch_);
  }
  for (Keypoint3D& k : pose->keypoints)
    if (k.valid() && (k.position_m - median).norm() > kBodyRadiusM) drop(k);
  if (left_hip_ < 0 || right_hip_ < 0) return;
  Keypoint3D& left = pose->keypoints[left_hip_];
  Keypoint3D& right = pose->keypoints[right_hip_];
  if (left.valid() && right.valid() &&
      (left.position_m - right.position_m).norm() > kMaxHipWidthM) {
    const bool left_farther =
        (left.position_m - median).norm() > (right.position_m - median).norm();
    drop(left_farther ? left : right);
  }
}

bool PeopleTracker::ExplainedAway(const FrameSet& set, const KeypointFrame3D& pose,
                                  const std::vector<const KeypointFrame3D*>& others) const {
  int views = 0;
  for (int c = 0; c < set.num_cameras(); ++c) {
    const int p = pose.person_per_view[c];
    if (p < 0) continue;
    ++views;
    bool explained = false;
    for (const KeypointFrame3D* other : others) {
      // Someone with a detection of their own in this view does not need this one.
      if (other->person_per_view[c] >= 0) continue;
      if (triangulator_->PersonDistanceM(set, c, p, *other, kMinCompared) <= config_.gate_m) {
        explained = true;
        break;
      }
    }
    if (!explained) return false;
  }
  return views > 0;
}

void PeopleTracker::MarkExplainedAway(const FrameSet& set,
                                      const std::vector<const KeypointFrame3D*>& people,
                                      int first_droppable, std::vector<char>* explained) {
  const int n = static_cast<int>(people.size());
  explained->assign(n, 0);
  order_.clear();
  for (int i = first_droppable; i < n; ++i) order_.push_back(i);
  auto views = [&](int i) {
    int v = 0;
    for (int p : people[i]->person_per_view) v += p >= 0;
    return v;
  };
  std::stable_sort(order_.begin(), order_.end(), [&](int a, int b) {
    return std::make_pair(views(a), people[a]->num_valid()) <
           std::make_pair(views(b), people[b]->num_valid());
  });
  for (int i : order_) {
    others_.clear();
    for (int j = 0; j < n; ++j)
      if (j != i && !(*explained)[j]) others_.push_back(people[j]);
    (*explained)[i] = ExplainedAway(set, *people[i], others_);
  }
}

bool PeopleTracker::Phantom(int views, int empty_views) const {
  return empty_views > 0 && empty_views >= config_.empty_view_share * (views + empty_views);
}

void PeopleTracker::AssociateTracks(const FrameSet& set) {
  const int T = static_cast<int>(tracks_.size());
  if (T == 0) return;
  const int cameras = set.num_cameras();
  predicted_.resize(T);
  for (int t = 0; t < T; ++t) {
    const Track& track = tracks_[t];
    predicted_[t] = track.last;
    const Eigen::Vector3d step = Predicted(track) - track.centre;
    // A hip the last frame lost, still held: where the body took it (HoldHips).
    const int hips[2] = {left_hip_, right_hip_};
    for (int h = 0; h < 2; ++h) {
      if (hips[h] < 0 || track.hip_age[h] == 0 || track.hip_age[h] > kHeldHipFrames) continue;
      Keypoint3D& k = predicted_[t].keypoints[hips[h]];
      if (k.valid()) continue;
      k.position_m = track.hip[h];
      k.num_views = 2;
    }
    for (Keypoint3D& k : predicted_[t].keypoints) k.position_m += step;
  }
  // assignment[t * cameras + c]: track t's detection in camera c.
  std::vector<int>& assignment = person_;
  assignment.assign(static_cast<size_t>(T) * cameras, -1);
  Eigen::MatrixXd cost;
  for (int c = 0; c < cameras; ++c) {
    const int n = static_cast<int>(taken_[c].size());
    if (n == 0) continue;
    cost.resize(T, n);
    for (int t = 0; t < T; ++t) {
      const double gate =
          std::min(config_.gate_m + config_.gate_growth_m * tracks_[t].missed, 4 * config_.gate_m);
      for (int p = 0; p < n; ++p) {
        const double d = triangulator_->PersonDistanceM(set, c, p, predicted_[t], kMinCompared);
        cost(t, p) = d <= gate ? d / gate : kInf;
      }
    }
    const std::vector<int> match = SolveAssignment(cost, 1.0);
    for (int t = 0; t < T; ++t) {
      if (match[t] < 0) continue;
      assignment[static_cast<size_t>(t) * cameras + c] = match[t];
      taken_[c][match[t]] = t;
    }
  }
  std::vector<int> person(cameras);
  for (int t = 0; t < T; ++t) {
    Track& track = tracks_[t];
    int views = 0;
    for (int c = 0; c < cameras; ++c) {
      person[c] = assignment[static_cast<size_t>(t) * cameras + c];
      views += person[c] >= 0;
    }
    if (views < config_.min_views) continue;
    triangulator_->TriangulatePerson(set, person, &predicted_[t], &track.current);
    const double jump_m = triangulator_->config().max_keypoint_jump_m +
                          config_.gate_growth_m * std::min(track.missed, kMaxPredictedFrames);
    DropStrayKeypoints(&predicted_[t], jump_m, &track.current);
    if (track.current.num_valid() < config_.min_keypoints) continue;
    if (Phantom(views, EmptyViews(set, track.current, person))) continue;
    track.seen = true;
    track.views = views;
  }
  // A track every one of whose detections is someone else's is where their rays meet: not
  // seen.
  people_.clear();
  seen_index_.clear();
  for (int t = 0; t < T; ++t) {
    if (!tracks_[t].seen) continue;
    people_.push_back(&tracks_[t].current);
    seen_index_.push_back(t);
  }
  MarkExplainedAway(set, people_, 0, &explained_);
  for (size_t i = 0; i < people_.size(); ++i) {
    if (!explained_[i]) continue;
    Track& track = tracks_[seen_index_[i]];
    track.seen = false;
    track.views = 0;
    ++stats_.explained_away;
    for (int c = 0; c < cameras; ++c)
      if (track.current.person_per_view[c] >= 0) taken_[c][track.current.person_per_view[c]] = -2;
  }
}

void PeopleTracker::BuildCandidates(const FrameSet& set) {
  const int cameras = set.num_cameras();
  const double min_confidence = triangulator_->config().min_confidence;
  auto usable = [&](int c, int p) {
    if (taken_[c][p] != -1) return false;
    int n = 0;
    for (const Keypoint2D& k : set.views[c].person(p)) n += k.detected() && k.confidence >= min_confidence;
    return n >= config_.min_keypoints;
  };
  // (ray distance, camera a, person p, camera b, person q), cheapest first.
  pairs_.clear();
  for (int a = 0; a < cameras; ++a) {
    for (int p = 0; p < static_cast<int>(taken_[a].size()); ++p) {
      if (!usable(a, p)) continue;
      for (int b = a + 1; b < cameras; ++b) {
        for (int q = 0; q < static_cast<int>(taken_[b].size()); ++q) {
          if (!usable(b, q)) continue;
          const double d = triangulator_->RayDistanceM(set, a, p, b, q, config_.min_keypoints);
          if (d <= config_.pair_gate_m) pairs_.emplace_back(d, a, p, b, q);
        }
      }
    }
  }
  std::sort(pairs_.begin(), pairs_.end());
  // Every pair grows into a candidate of its own, whether or not another candidate uses its
  // detections: which of them are people is chosen once all are known (ChooseCandidates). A
  // pair inside a candidate already tried (kept or not) would grow into it again, and is
  // skipped: growing every pair took the association's p99 in `mocap bench --subjects 4` from
  // 0.32 to 0.80 ms for the same figures (someone seen in only two views, both inside a
  // phantom grown over them, would have no candidate of their own; none was on the dev split).
  num_candidates_ = 0;
  tried_.clear();
  std::vector<int> person(cameras);
  for (const auto& [distance, a, p, b, q] : pairs_) {
    bool inside = false;
    for (const std::vector<int>& t : tried_) inside |= t[a] == p && t[b] == q;
    if (inside) continue;
    std::fill(person.begin(), person.end(), -1);
    person[a] = p;
    person[b] = q;
    triangulator_->TriangulatePerson(set, person, nullptr, &candidate_);
    if (candidate_.num_valid() < config_.min_keypoints) continue;
    bool grown = false;
    for (int c = 0; c < cameras; ++c) {
      if (c == a || c == b) continue;
      double best = config_.gate_m;
      for (int r = 0; r < static_cast<int>(taken_[c].size()); ++r) {
        if (taken_[c][r] != -1) continue;
        const double d = triangulator_->PersonDistanceM(set, c, r, candidate_, kMinCompared);
        if (d <= best) {
          best = d;
          person[c] = r;
        }
      }
      grown |= person[c] >= 0;
    }
    tried_.push_back(person);
    if (grown) triangulator_->TriangulatePerson(set, person, nullptr, &candidate_);
    DropStrayKeypoints(nullptr, 0, &candidate_);
    int views = 0;
    for (int c = 0; c < cameras; ++c) views += person[c] >= 0;
    Eigen::Vector3d centre;
    if (views < config_.min_views || candidate_.num_valid() < config_.min_keypoints ||
        !Centre(candidate_, &centre))
      continue;
    const int empty_views = EmptyViews(set, candidate_, person);
    if (Phantom(views, empty_views)) continue;
    bool known = false;
    for (int i = 0; i < num_candidates_; ++i) known |= candidates_[i].person == person;
    if (known) continue;
    if (num_candidates_ == static_cast<int>(candidates_.size())) candidates_.emplace_back();
    Candidate& added = candidates_[num_candidates_++];
    added.person = person;
    std::swap(added.pose, candidate_);
    added.centre = centre;
    added.views = views;
    added.empty_views = empty_views;
  }
}

void PeopleTracker::ChooseCandidates(const FrameSet& set) {
  // The set of candidates, no two sharing a detection, that explains the most detections with
  // the fewest people: each weighs its views less one, then (to break ties) a little per
  // keypoint. Where the rays of several people meet where nobody stands, the phantom there is
  // made of detections the people themselves explain too: choosing it adds a person and
  // explains nothing more, so the people win, however well its rays meet.
  const int n = num_candidates_;
  chosen_.clear();
  if (n == 0) return;
  weight_.resize(n);
  order_.resize(n);
  for (int i = 0; i < n; ++i) {
    weight_[i] = candidates_[i].views - 1 + 1e-4 * candidates_[i].pose.num_valid();
    order_[i] = i;
  }
  std::stable_sort(order_.begin(), order_.end(),
                   [&](int a, int b) { return weight_[a] > weight_[b]; });
  // used_[c][p]: detection p of camera c is in the set being built.
  used_.resize(set.num_cameras());
  for (int c = 0; c < set.num_cameras(); ++c) used_[c].assign(taken_[c].size(), 0);
  suffix_.assign(n + 1, 0.0);
  for (int k = n - 1; k >= 0; --k) suffix_[k] = suffix_[k + 1] + weight_[order_[k]];
  std::vector<int> current;
  double best = -1;
  int nodes = 0;
  // Depth-first over the candidates, heaviest first, taking each before leaving it out: the
  // first set reached is the greedy one, and the search stops after kMaxChoiceNodes steps
  // with the best found.
  auto search = [&](auto&& self, int k, double total) -> void {
    if (total > best) {
      best = total;
      chosen_ = current;
    }
    if (k == n || ++nodes > kMaxChoiceNodes || total + suffix_[k] <= best) return;
    const Candidate& candidate = candidates_[order_[k]];
    bool free = true;
    for (size_t c = 0; c < candidate.person.size(); ++c)
      free &= candidate.person[c] < 0 || !used_[c][candidate.person[c]];
    if (free) {
      for (size_t c = 0; c < candidate.person.size(); ++c)
        if (candidate.person[c] >= 0) used_[c][candidate.person[c]] = 1;
      current.push_back(order_[k]);
      self(self, k + 1, total + weight_[order_[k]]);
      current.pop_back();
      for (size_t c = 0; c < candidate.person.size(); ++c)
        if (candidate.person[c] >= 0) used_[c][candidate.person[c]] = 0;
    }
    self(self, k + 1, total);
  };
  search(search, 0, 0.0);
  stats_.not_chosen += n - chosen_.size();
  // In the order they were proposed (cheapest pair first), as before the choice.
  std::sort(chosen_.begin(), chosen_.end());
}

void PeopleTracker::ProposeCandidates(const FrameSet& set) {
  const int cameras = set.num_cameras();
  BuildCandidates(set);
  ChooseCandidates(set);
  for (int chosen : chosen_) {
    Candidate& c = candidates_[chosen];
    const std::vector<int>& person = c.person;
    const Eigen::Vector3d centre = c.centre;
    const int views = c.views;
    const int empty_views = c.empty_views;
    std::swap(candidate_, c.pose);
    for (int v = 0; v < cameras; ++v)
      if (person[v] >= 0) taken_[v][person[v]] = -2;
    // A live track this near: the candidate is that track's (its gate missed it), or a
    // second copy of it. A track seen this frame claims what lies within duplicate_radius_m
    // of it; one not seen for a while, what lies where it could have gone since (as for
    // re-acquisition).
    int nearest = -1;
    double nearest_score = kInf;
    for (int t = 0; t < static_cast<int>(tracks_.size()); ++t) {
      const Track& track = tracks_[t];
      const double radius =
          track.seen ? config_.duplicate_radius_m
                     : std::max(config_.duplicate_radius_m,
                                std::min(config_.reacquire_radius_m,
                                         config_.duplicate_radius_m +
                                             track.velocity.norm() * (track.missed + 1)));
      const Eigen::Vector3d from = track.seen ? Centre(track.current) : Predicted(track);
      const double d = (from - centre).norm();
      if (d <= radius && d / radius < nearest_score) {
        nearest_score = d / radius;
        nearest = t;
      }
    }
    if (nearest >= 0) {
      Track& track = tracks_[nearest];
      if (track.seen) {
        ++stats_.duplicates_dropped;
      } else {
        track.current = candidate_;
        track.seen = true;
        track.views = views;
      }
      continue;
    }
    ++stats_.candidates;
    Track track;
    track.current = candidate_;
    track.seen = true;
    track.views = views;
    track.empty_views = empty_views;
    new_tracks_.push_back(std::move(track));
  }
  // New people every one of whose detections is someone else's (seen, or new this frame):
  // where the rays of people hidden behind others meet. Nothing is tracked yet at the start,
  // so the depth test above cannot tell; once everyone is known, this can.
  const int N = static_cast<int>(new_tracks_.size());
  people_.clear();
  for (const Track& t : tracks_)
    if (t.seen) people_.push_back(&t.current);
  const int first_new = static_cast<int>(people_.size());
  for (const Track& t : new_tracks_) people_.push_back(&t.current);
  MarkExplainedAway(set, people_, first_new, &explained_);
  size_t kept = 0;
  for (int n = 0; n < N; ++n) {
    if (explained_[first_new + n]) {
      ++stats_.explained_away;
      continue;
    }
    if (kept != static_cast<size_t>(n)) new_tracks_[kept] = std::move(new_tracks_[n]);
    ++kept;
  }
  new_tracks_.resize(kept);
}

int PeopleTracker::BodyStep(const Track& track, Eigen::Vector3d* step) {
  *step = Eigen::Vector3d::Zero();
  if (track.last.keypoints.empty()) return 0;
  int shared = 0;
  for (int axis = 0; axis < 3; ++axis) {
    scratch_.clear();
    for (size_t k = 0; k < track.current.keypoints.size(); ++k) {
      const Keypoint3D& now = track.current.keypoints[k];
      const Keypoint3D& before = track.last.keypoints[k];
      if (now.valid() && before.valid())
        scratch_.push_back(now.position_m[axis] - before.position_m[axis]);
    }
    shared = static_cast<int>(scratch_.size());
    if (shared == 0) return 0;
    (*step)[axis] = MedianInPlace(&scratch_);
  }
  return shared;
}

void PeopleTracker::HoldHips(const Eigen::Vector3d& step, Track* track) {
  const int hips[2] = {left_hip_, right_hip_};
  for (int h = 0; h < 2; ++h) {
    if (hips[h] < 0) continue;
    const Keypoint3D& k = track->current.keypoints[hips[h]];
    if (k.valid()) {
      track->hip[h] = k.position_m;
      track->hip_age[h] = 0;
    } else if (track->hip_age[h] < kHeldHipFrames) {
      track->hip[h] += step;
      ++track->hip_age[h];
    } else {
      track->hip_age[h] = kNoHip;
    }
  }
}

void PeopleTracker::UpdateTracks() {
  for (Track& t : tracks_) {
    if (!t.seen) {
      ++t.missed;
      continue;
    }
    Eigen::Vector3d body_step;
    const int shared = BodyStep(t, &body_step);
    HoldHips(body_step, &t);
    Eigen::Vector3d centre = t.centre;
    Centre(t.current, &centre);
    // The body's step, not the centre's: a frame that lost the hips has its centre on the
    // keypoints it kept (the legs alone are half a metre lower), and that jump sent the
    // prediction away from the person.
    const Eigen::Vector3d step =
        (shared < kMinCompared ? Eigen::Vector3d(centre - t.centre) : body_step) / (t.missed + 1);
    t.velocity = t.hits > 1 ? Eigen::Vector3d(0.5 * t.velocity + 0.5 * step) : step;
    t.centre = centre;
    std::swap(t.last, t.current);
    ++t.hits;
    t.missed = 0;
  }
  const int64_t max_gone_frames = static_cast<int64_t>(std::floor(config_.reacquire_s * fps_));
  for (Track& t : new_tracks_) {
    HoldHips(Eigen::Vector3d::Zero(), &t);  // nothing seen before: no step
    Centre(t.current, &t.centre);
    std::swap(t.last, t.current);
    t.hits = 1;
    // Someone lost not long ago, near here: this may be them back.
    double best = kInf;
    for (const LostSubject& lost : lost_subjects_) {
      const int64_t gone = frame_index_ - lost.frame;
      if (gone > max_gone_frames) continue;
      bool claimed = false;
      for (const Track& other : tracks_) claimed |= other.reacquire_id == lost.id;
      for (const Track& other : new_tracks_) claimed |= other.reacquire_id == lost.id;
      if (claimed) continue;
      const double radius =
          config_.reacquire_radius_m + std::min(1.0, lost.speed_m_per_frame * gone);
      const double d = (t.centre - lost.centre).norm();
      if (d <= radius && d < best) {
        best = d;
        t.reacquire_id = lost.id;
      }
    }
    tracks_.push_back(std::move(t));
  }
  new_tracks_.clear();

  int confirmed = 0;
  for (const Track& t : tracks_) confirmed += t.id > 0 && t.missed < config_.drop_frames;
  size_t kept = 0;
  for (size_t i = 0; i < tracks_.size(); ++i) {
    Track& t = tracks_[i];
    if (t.id == 0 && t.missed > config_.tentative_max_misses) continue;  // never confirmed
    if (t.id > 0 && t.missed >= config_.drop_frames) {
      lost_subjects_.push_back({t.id, frame_index_ - t.missed, t.centre, t.velocity.norm()});
      lost_.push_back(t.id);
      ++stats_.subjects_lost;
      continue;
    }
    const bool at_once = t.hits == 1 && config_.confirm_views > 0 &&
                         t.views >= config_.confirm_views && t.empty_views == 0;
    if (t.id == 0 && (t.hits >= config_.confirm_frames || at_once) && t.missed == 0) {
      if (confirmed < config_.max_subjects) {
        if (t.reacquire_id > 0) {
          t.id = t.reacquire_id;
          ++stats_.subjects_reacquired;
          lost_subjects_.erase(
              std::remove_if(lost_subjects_.begin(), lost_subjects_.end(),
                             [&](const LostSubject& l) { return l.id == t.id; }),
              lost_subjects_.end());
        } else {
          t.id = next_id_++;
        }
        t.reacquire_id = 0;
        ++confirmed;
        ++stats_.subjects_confirmed;
        appeared_.push_back(t.id);
      } else {
        ++stats_.over_max_subjects;
      }
    }
    if (kept != i) tracks_[kept] = std::move(t);
    ++kept;
  }
  tracks_.resize(kept);
  lost_subjects_.erase(std::remove_if(lost_subjects_.begin(), lost_subjects_.end(),
                                      [&](const LostSubject& l) {
                                        return frame_index_ - l.frame > max_gone_frames;
                                      }),
                       lost_subjects_.end());
}

void PeopleTracker::FillOutput() {
  size_t n = 0;
  for (const Track& t : tracks_) n += t.id > 0;
  subjects_.resize(n);
  size_t i = 0;
  for (const Track& t : tracks_) {
    if (t.id == 0) continue;
    TrackedSubject& s = subjects_[i++];
    s.id = t.id;
    s.seen = t.missed == 0;
    s.missed = t.missed;
    s.views = s.seen ? t.views : 0;
    if (s.seen) s.keypoints = t.last;
  }
  std::sort(subjects_.begin(), subjects_.end(),
            [](const TrackedSubject& a, const TrackedSubject& b) { return a.id < b.id; });
}

}  // namespace mocap
