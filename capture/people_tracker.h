// Several people in the volume: which detections in which views are the same person
// (association), and who that person is over time (tracking, stable subject ids).
//
// Per frame:
//  1. Prediction: each live track's keypoints moved by its velocity (the body's step between
//     the frames it was seen in: the median step of the keypoints seen in both; smoothed)
//     times the frames since it was last seen (at most 3).
//  2. Seeded association: per view, the tracks and the view's detections are matched by the
//     Hungarian method (capture/assignment.h) on Triangulator::PersonDistanceM (how far a
//     detection's rays pass from the predicted keypoints, in metres at their depth), gated by
//     `gate_m` (+ `gate_growth_m` per frame unseen). Each track is then triangulated from its
//     views with the triangulator's per-keypoint outlier rejection, its last keypoints as the
//     prior: a limb one view took from someone else is out-voted by the other views.
//  3. The rest: detections no track explains are grouped across views. Every pair of views
//     proposes pairs of detections whose rays meet (Triangulator::RayDistanceM within
//     `pair_gate_m`), cheapest first; each pair (but one inside a candidate already grown)
//     is triangulated, grows by the detection no track took of each other view that lies
//     within `gate_m` of it, and is triangulated again. It is a candidate when it has
//     `min_views` views and `min_keypoints` keypoints, and is not a phantom (below).
//     Candidates may share detections; the frame's people are the set of them, no two
//     sharing one, that explains the most detections with the fewest people (each weighs its
//     views less one; exact search, heaviest first, bounded). A detection in one view only
//     (a ghost, someone only one camera sees) never becomes a candidate.
//     Rays of different people can meet where nobody stands (people in a ring around the
//     volume's centre meet there): such a phantom is explained by the views it came from, but
//     the other cameras that look at its place see nobody there. A view is empty for a person
//     when the person's projection lies in its image and no detection of that view covers
//     half of the projection's box: anyone's (someone in front of a hidden person covers
//     them), except a track's whose place is more than 0.3 m farther from that camera (it
//     would stand behind the person, and be the one hidden).
//     A candidate or track whose empty views are at least `empty_view_share` of the views that
//     look at it (empty + used) is a phantom and not seen. Subjects too: one confirmed while
//     others covered its place in the views (a crowd on four cameras) is dropped once they
//     do not.
//     A person every one of whose detections lies within `gate_m` of someone else seen this
//     frame who has no detection of their own in that view is made of others' detections:
//     where the rays of people hidden behind others meet (four performers in a square on four
//     cameras meet at its centre, and every view that looks there is covered from in front),
//     or someone between two close performers made of a view of each. Tracks are tested once
//     all are associated, new people once all are proposed, worst first (fewest views, then
//     keypoints) against those not dropped; neither is seen.
//  4. A candidate near a live track is that track's: within `duplicate_radius_m` of a track
//     seen this frame it is a second copy (dropped); near where a track not seen this frame
//     would be (duplicate_radius_m + its speed times the frames unseen, at most
//     reacquire_radius_m) it is that track's observation (its gate missed it). The others
//     start tentative tracks.
//
// Tracks and ids (hysteresis):
//  - a tentative track becomes a subject once seen in `confirm_frames` frames (the last of
//    them this one), or at once when a new person is seen in `confirm_views` views and no
//    view looking at its place is empty (a ghost is in one view, a phantom leaves views
//    empty); it is dropped when missed more than `tentative_max_misses` frames in a
//    row before that;
//  - a subject missed `drop_frames` frames in a row is lost; a candidate that starts within
//    `reacquire_s` of the loss, with its hip centre within `reacquire_radius_m` (+ the track's
//    speed times the time gone, at most 1 m more) of where the subject was last seen, becomes
//    that subject again when confirmed (same id);
//  - at most `max_subjects` subjects: tentative tracks beyond that wait (counted in
//    stats().over_max_subjects per frame) and take a place when one frees.
// Subject ids count up from 1 and are never reused for someone else.
//
// Deterministic: the same frames give the same ids. Not thread-safe.
#pragma once

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <tuple>
#include <vector>

#include "capture/keypoint_frame.h"
#include "capture/triangulation.h"

namespace mocap {

struct PeopleTrackerConfig {
  int max_subjects = 4;
  int confirm_frames = 3;
  int confirm_views = 3;  // a new person this well seen is a subject at once (0: never)
  int tentative_max_misses = 2;
  int drop_frames = 15;
  double reacquire_s = 5.0;
  double reacquire_radius_m = 1.0;
  int min_views = 2;
  int min_keypoints = 8;  // triangulated keypoints a person needs in a frame
  double gate_m = 0.25;   // a tracked person's detections lie this near its predicted keypoints
  double gate_growth_m = 0.05;      // per frame unseen, up to 4x gate_m
  double pair_gate_m = 0.08;        // two detections of a new person: median ray distance
  double duplicate_radius_m = 0.5;  // a candidate this near a live track is that track
  double empty_view_share = 0.5;    // a person this many looking views see empty is a phantom

  // Throws InputError (source "tracking") naming the bad field.
  void Check() const;
};

struct PeopleTrackerStats {
  uint64_t frames = 0;
  uint64_t candidates = 0;           // new people proposed (tentative tracks started or fed)
  uint64_t subjects_confirmed = 0;   // subjects that appeared (new or re-acquired)
  uint64_t subjects_reacquired = 0;  // of those, a lost subject back under its id
  uint64_t subjects_lost = 0;
  uint64_t over_max_subjects = 0;   // frames x tentative tracks held back by max_subjects
  uint64_t duplicates_dropped = 0;  // candidates that were a live track's own detections
  uint64_t explained_away = 0;      // people (new or tracked) made only of others' detections
  uint64_t not_chosen = 0;          // new people left out: others explain their detections better
};

// One subject in the frame just processed.
struct TrackedSubject {
  int id = 0;                 // 1, 2, ...
  bool seen = false;          // found this frame: `keypoints` hold its triangulation
  int missed = 0;             // frames in a row it was not found (0 when seen)
  int views = 0;              // views that contributed this frame
  KeypointFrame3D keypoints;  // valid when seen; person_per_view says which detection
};

class PeopleTracker {
 public:
  // The triangulator must outlive the tracker; the tracker calls its Prepare() and
  // TriangulatePerson() (never Triangulate(), so a single-person caller's state is untouched).
  PeopleTracker(Triangulator* triangulator, double fps, const PeopleTrackerConfig& config);

  // Processes one frame set. After it: subjects() the confirmed subjects, sorted by id;
  // appeared() / lost() the ids that became subjects or were lost in this frame.
  void Update(const FrameSet& set);

  const std::vector<TrackedSubject>& subjects() const { return subjects_; }
  const std::vector<int>& appeared() const { return appeared_; }
  const std::vector<int>& lost() const { return lost_; }
  const PeopleTrackerStats& stats() const { return stats_; }
  const PeopleTrackerConfig& config() const { return config_; }

 private:
  static constexpr int kNoHip = 1 << 20;  // Track::hip_age of a hip never triangulated
  static constexpr int kHeldHipFrames = 1;
  struct Track {
    int id = 0;                                          // 0 while tentative
    int reacquire_id = 0;                                // tentative: the lost subject it would be
    int hits = 0;                                        // frames seen
    int missed = 0;                                      // frames in a row not seen
    KeypointFrame3D last;                                // last triangulation
    Eigen::Vector3d centre = Eigen::Vector3d::Zero();    // hip centre (or centroid) when last seen
    Eigen::Vector3d velocity = Eigen::Vector3d::Zero();  // m per frame, smoothed
    // The left and right hip as last triangulated, and the frames seen since (HoldHips).
    std::array<Eigen::Vector3d, 2> hip = {Eigen::Vector3d::Zero(), Eigen::Vector3d::Zero()};
    std::array<int, 2> hip_age = {kNoHip, kNoHip};
    // This frame.
    bool seen = false;
    int views = 0;
    int empty_views = 0;
    KeypointFrame3D current;
  };
  struct Candidate {
    std::vector<int> person;  // per camera: its detection, or -1
    KeypointFrame3D pose;
    Eigen::Vector3d centre = Eigen::Vector3d::Zero();
    int views = 0;
    int empty_views = 0;
  };
  // Steps of ChooseCandidates' search before it keeps the best set found (a frame of new
  // people takes a few hundred).
  static constexpr int kMaxChoiceNodes = 20000;
  struct LostSubject {
    int id = 0;
    int64_t frame = 0;  // frame index it was last seen at
    Eigen::Vector3d centre = Eigen::Vector3d::Zero();
    double speed_m_per_frame = 0;
  };

  // A seen track's hips: triangulated this frame, or, for one the frame lost, held from the last
  // frame moved by the body's step (the median step of the keypoints seen in both), for up to
  // kHeldHipFrames frames seen without it. The next frame's prediction holds them, so the jump
  // check still sees hips: a hip triangulated on a neighbour is dropped instead of carrying the
  // track over to them. (The centre stays the hips' or, without them, the centroid's: a centre
  // on held hips cost the crowd of four 1.0 m apart 0.6 % more missed and 0.7 % more false.)
  void HoldHips(const Eigen::Vector3d& step, Track* track);  // step: BodyStep's
  // The body's step from track.last to track.current: per axis, the median of the steps of the
  // keypoints valid in both. Returns how many those are (0: step is zero).
  int BodyStep(const Track& track, Eigen::Vector3d* step);

  void AssociateTracks(const FrameSet& set);
  // New people from the detections no track took: BuildCandidates grows every pair of views
  // whose rays meet into a candidate, ChooseCandidates picks the ones that are people (no two
  // sharing a detection), and ProposeCandidates gives them to tracks or starts new ones.
  void BuildCandidates(const FrameSet& set);
  void ChooseCandidates(const FrameSet& set);
  void ProposeCandidates(const FrameSet& set);
  void UpdateTracks();
  // The present views, not in `person`, that look at the pose's place and show nobody there.
  int EmptyViews(const FrameSet& set, const KeypointFrame3D& pose, const std::vector<int>& person);
  bool Phantom(int views, int empty_views) const;
  // Every view of `pose` (its person_per_view) holds a detection within gate_m of one of
  // `others` that has no detection of its own in that view: each is someone else's.
  bool ExplainedAway(const FrameSet& set, const KeypointFrame3D& pose,
                     const std::vector<const KeypointFrame3D*>& others) const;
  // (*explained)[i]: people[i] (i >= first_droppable) is explained away by the people not
  // marked. Tested worst first (fewest views, then fewest keypoints), so that of two that
  // explain each other (one person's detections split between two) the better stays.
  void MarkExplainedAway(const FrameSet& set, const std::vector<const KeypointFrame3D*>& people,
                         int first_droppable, std::vector<char>* explained);
  // Drops the keypoints two views placed where the person cannot be (rays of something else
  // that happen to meet): farther than jump_m from its predicted keypoint, or from the
  // median of its keypoints than a body reaches, or (of two hips) farther from the other hip
  // than hips lie apart.
  void DropStrayKeypoints(const KeypointFrame3D* predicted, double jump_m, KeypointFrame3D* pose);
  bool Centre(const KeypointFrame3D& pose, Eigen::Vector3d* centre) const;
  Eigen::Vector3d Centre(const KeypointFrame3D& pose) const;  // infinite when it has none
  Eigen::Vector3d Predicted(const Track& track) const;        // its centre this frame
  void FillOutput();

  Triangulator* triangulator_;
  double fps_;
  PeopleTrackerConfig config_;
  int left_hip_ = -1, right_hip_ = -1;
  std::vector<Track> tracks_;  // in order of creation
  std::vector<LostSubject> lost_subjects_;
  int next_id_ = 1;
  int64_t frame_index_ = 0;
  PeopleTrackerStats stats_;

  std::vector<TrackedSubject> subjects_;
  std::vector<int> appeared_, lost_;
  // Per-frame buffers.
  std::vector<std::vector<int>> taken_;  // per camera, per detection: the track index, or -1
  std::vector<KeypointFrame3D> predicted_;
  std::vector<int> person_;
  KeypointFrame3D candidate_;
  // Per camera, per detection: the box of its detected keypoints (x0, y0, x1, y1).
  std::vector<std::vector<Eigen::Vector4d>> boxes_;
  std::vector<Eigen::Vector3d> points_;
  std::vector<Eigen::Vector2d> pixels_;
  std::vector<double> scratch_;
  std::vector<Track> new_tracks_;
  std::vector<char> explained_;
  std::vector<const KeypointFrame3D*> people_, others_;
  std::vector<int> seen_index_, order_;
  std::vector<std::tuple<double, int, int, int, int>> pairs_;
  std::vector<std::vector<int>> tried_;  // BuildCandidates: the grown pairs' views
  std::vector<Candidate> candidates_;    // the first num_candidates_ are this frame's
  int num_candidates_ = 0;
  std::vector<int> chosen_;
  std::vector<double> weight_, suffix_;
  std::vector<std::vector<char>> used_;
};

}  // namespace mocap
