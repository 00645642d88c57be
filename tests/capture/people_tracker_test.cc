#include "capture/people_tracker.h"

#include <gtest/gtest.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <map>
#include <random>

#include "ik/input_error.h"
#include "tests/capture/test_util.h"

namespace mocap {
namespace {

constexpr double kFps = 30.0;

// A scene of people walking straight lines through an 8-camera ring, filmed with pixel noise;
// each view lists its detections in a random order. Frame() returns the set and records, per
// view, which person each detection is (-1 for a ghost).
class Scene {
 public:
  struct Walker {
    Walker(const Eigen::Vector3d& from, const Eigen::Vector3d& to) : start(from), end(to) {}
    Eigen::Vector3d start, end;  // floor positions over `frames`
    int first = 0, last = 1 << 30;  // frames it is in the volume
    std::vector<int> only_cameras;  // non-empty: seen by these cameras only
    // With only_cameras: in the other views someone near the camera hides it, a detection (-2
    // in `who`) that covers the walker's outline: keypoints strewn over the outline's box
    // grown this many times (so no two views make it a person).
    float hidden_by = 0.0f;
    int hidden_until = 1 << 30;  // from this frame on nobody hides it: those views are empty
    bool flicker = false;        // missing from every view on odd frames
    double heading_rad = 0;      // the pose turned about the vertical by this much
    bool flat = false;           // no keypoint off the body's midline to the side
    double scale = 1;            // the pose scaled about the point 2.2 m above its place
  };

  Scene(std::vector<Walker> walkers, int frames, uint64_t seed = 1,
        Rig rig = test::TestRing(8, 5.0), float noise_px = 1.5f)
      : rig_(std::move(rig)), walkers_(std::move(walkers)), frames_(frames), rng_(seed),
        noise_px_(noise_px) {}

  const Rig& rig() const { return rig_; }
  Eigen::Vector3d Position(int w, int f) const {
    const double a = std::clamp(f / static_cast<double>(frames_ - 1), 0.0, 1.0);
    return walkers_[w].start + a * (walkers_[w].end - walkers_[w].start);
  }
  std::vector<Eigen::Vector3d> Truth(int w, int f) const {
    const Eigen::Vector3d at = Position(w, f);
    const Eigen::Matrix3d turn =
        Eigen::AngleAxisd(walkers_[w].heading_rad, Eigen::Vector3d::UnitY()).toRotationMatrix();
    std::vector<Eigen::Vector3d> pose = test::Pose(at);
    for (Eigen::Vector3d& p : pose) {
      if (walkers_[w].flat) p.x() = at.x();
      p = at + turn * (p - at);
      const Eigen::Vector3d pivot = at + Eigen::Vector3d(0, 2.2, 0);
      p = pivot + walkers_[w].scale * (p - pivot);
    }
    return pose;
  }
  bool Visible(int w, int f, int c) const {
    const Walker& walker = walkers_[w];
    if (f < walker.first || f > walker.last || (walker.flicker && f % 2 == 1)) return false;
    return walker.only_cameras.empty() || std::count(walker.only_cameras.begin(),
                                                     walker.only_cameras.end(), c) > 0;
  }

  // `ghosts`: one ghost detection per frame in camera (f % 8), a person-shaped detection
  // that is nobody.
  FrameSet Frame(int f, bool ghosts, std::vector<std::vector<int>>* who) {
    std::vector<std::vector<Eigen::Vector3d>> everyone;
    for (size_t w = 0; w < walkers_.size(); ++w) everyone.push_back(Truth(static_cast<int>(w), f));
    FrameSet all = test::Project(rig_, everyone);
    FrameSet set = all;
    set.frame_number = f;
    who->assign(rig_.size(), {});
    std::normal_distribution<float> noise(0.0f, noise_px_);
    std::uniform_real_distribution<float> shift(-400.0f, 400.0f);
    const int K = Halpe26().size();
    for (int c = 0; c < rig_.size(); ++c) {
      std::vector<int> order;
      for (size_t w = 0; w < walkers_.size(); ++w)
        if (Visible(static_cast<int>(w), f, c)) order.push_back(static_cast<int>(w));
      if (ghosts && c == f % rig_.size()) order.push_back(-1);
      for (size_t w = 0; w < walkers_.size(); ++w)
        if (walkers_[w].hidden_by > 0 && f < walkers_[w].hidden_until &&
            !Visible(static_cast<int>(w), f, c))
          order.push_back(-2 - static_cast<int>(w));
      std::shuffle(order.begin(), order.end(), rng_);
      CameraFrame2D& v = set.views[c];
      v.Resize(&Halpe26(), static_cast<int>(order.size()));
      for (size_t i = 0; i < order.size(); ++i) {
        const int w = order[i];
        // A ghost: someone's outline moved elsewhere in the image. Someone in front: a
        // hidden walker's outline, grown.
        const int source = w >= 0 ? w : w == -1 ? 0 : -2 - w;
        const float dx = w != -1 ? 0.0f : 250.0f + shift(rng_), dy = w != -1 ? 0.0f : shift(rng_) / 4;
        const float grow = w <= -2 ? walkers_[source].hidden_by : 1.0f;
        Eigen::Vector2f low(1e9f, 1e9f), high(-1e9f, -1e9f);
        for (const Keypoint2D& k : all.views[c].person(source)) {
          low = low.cwiseMin(Eigen::Vector2f(k.x, k.y));
          high = high.cwiseMax(Eigen::Vector2f(k.x, k.y));
        }
        const Eigen::Vector2f centre = 0.5f * (low + high), half = 0.5f * grow * (high - low);
        std::uniform_real_distribution<float> strewn(-1.0f, 1.0f);
        for (int k = 0; k < K; ++k) {
          const Keypoint2D& exact = all.views[c].person(source)[k];
          Keypoint2D& out = v.person(static_cast<int>(i))[k];
          if (w <= -2) {
            out = Keypoint2D{centre.x() + half.x() * strewn(rng_), centre.y() + half.y() * strewn(rng_), 0.9f};
          } else {
            out = Keypoint2D{exact.x + dx + noise(rng_), exact.y + dy + noise(rng_), 0.9f};
          }
        }
        v.track_ids[i] = 0;
      }
      (*who)[c] = order;
    }
    return set;
  }

 private:
  Rig rig_;
  std::vector<Walker> walkers_;
  int frames_;
  std::mt19937 rng_;
  float noise_px_;
};

// Runs the tracker over the scene; per frame, the subject id each walker got (0: none), from
// the detections its keypoints were triangulated from.
struct TrackRun {
  std::vector<std::map<int, int>> id_of_walker;  // per frame: walker -> subject id
  std::vector<double> worst_error_m;             // per frame, over the subjects seen
  int appeared = 0, lost = 0;
  PeopleTrackerStats stats;
};

TrackRun Track(Scene& scene, int frames, const PeopleTrackerConfig& config = {}, bool ghosts = false) {
  Triangulator triangulator(scene.rig(), Halpe26());
  PeopleTracker tracker(&triangulator, kFps, config);
  TrackRun run;
  std::vector<std::vector<int>> who;
  for (int f = 0; f < frames; ++f) {
    const FrameSet set = scene.Frame(f, ghosts, &who);
    tracker.Update(set);
    run.appeared += static_cast<int>(tracker.appeared().size());
    run.lost += static_cast<int>(tracker.lost().size());
    std::map<int, int> ids;
    double worst = 0;
    for (const TrackedSubject& s : tracker.subjects()) {
      if (!s.seen) continue;
      // The walker most of its views' detections belong to.
      std::map<int, int> votes;
      for (int c = 0; c < set.num_cameras(); ++c) {
        const int p = s.keypoints.person_per_view[c];
        if (p >= 0) ++votes[who[c][p]];
      }
      const int walker = std::max_element(votes.begin(), votes.end(), [](auto& a, auto& b) {
                           return a.second < b.second;
                         })->first;
      EXPECT_GE(walker, 0) << "frame " << f << ": subject " << s.id << " is a ghost";
      if (walker < 0) continue;
      EXPECT_EQ(ids.count(walker), 0u) << "frame " << f << ": walker " << walker << " twice";
      ids[walker] = s.id;
      const std::vector<Eigen::Vector3d> truth = scene.Truth(walker, f);
      for (int k = 0; k < Halpe26().size(); ++k)
        if (s.keypoints.keypoints[k].valid())
          worst = std::max(worst, (s.keypoints.keypoints[k].position_m - truth[k]).norm());
    }
    run.id_of_walker.push_back(ids);
    run.worst_error_m.push_back(worst);
  }
  run.stats = tracker.stats();
  return run;
}

// Every walker kept one id from the frame it first got one, ids distinct.
void ExpectStableIds(const TrackRun& run, int walkers, int from_frame) {
  std::map<int, int> first;
  for (size_t f = from_frame; f < run.id_of_walker.size(); ++f) {
    EXPECT_EQ(static_cast<int>(run.id_of_walker[f].size()), walkers) << "frame " << f;
    for (const auto& [walker, id] : run.id_of_walker[f]) {
      auto [it, inserted] = first.emplace(walker, id);
      EXPECT_EQ(it->second, id) << "frame " << f << ": walker " << walker << " switched ids";
    }
  }
  std::vector<int> ids;
  for (const auto& [walker, id] : first) ids.push_back(id);
  std::sort(ids.begin(), ids.end());
  EXPECT_EQ(std::unique(ids.begin(), ids.end()), ids.end());
}

TEST(PeopleTracker, FourPeopleWithCrossingPathsKeepTheirIdsInShuffledViews) {
  // Two pairs walk towards each other and pass 0.7 m apart; every view lists them in a new
  // order each frame.
  Scene scene({{{-1.5, 0, -0.35}, {1.5, 0, -0.35}},
               {{1.5, 0, 0.35}, {-1.5, 0, 0.35}},
               {{-0.35, 0, 1.8}, {-0.35, 0, -1.8}},
               {{1.2, 0, -1.5}, {1.2, 0, 1.5}}},
              90);
  const TrackRun run = Track(scene, 90);
  const PeopleTrackerConfig config;
  EXPECT_EQ(run.appeared, 4);
  EXPECT_EQ(run.lost, 0);
  ExpectStableIds(run, 4, config.confirm_frames - 1);
  for (size_t f = config.confirm_frames; f < run.worst_error_m.size(); ++f)
    EXPECT_LT(run.worst_error_m[f], 0.03) << "frame " << f;
}

TEST(PeopleTracker, AGhostInOneViewNeverBecomesAPerson) {
  Scene scene({{{-1, 0, 0}, {1, 0, 0}}, {{0, 0, 1.2}, {0, 0, -1.2}}}, 60);
  const TrackRun run = Track(scene, 60, {}, /*ghosts=*/true);
  EXPECT_EQ(run.appeared, 2);
  ExpectStableIds(run, 2, PeopleTrackerConfig{}.confirm_frames - 1);
  EXPECT_EQ(run.stats.candidates, 2u);
}

TEST(PeopleTracker, SomeoneSeenByOneCameraOnlyIsNotASubject) {
  Scene::Walker single{{1.5, 0, 1.5}, {1.5, 0, 1.0}};
  single.only_cameras = {2};
  Scene scene({{{-1, 0, 0}, {1, 0, 0}}, single}, 40);
  const TrackRun run = Track(scene, 40);
  EXPECT_EQ(run.appeared, 1);
  EXPECT_EQ(run.stats.candidates, 1u);
}

TEST(PeopleTracker, APlaceTwoViewsAgreeOnButTheOthersSeeEmptyIsNotAPerson) {
  // Rays of different people that meet where nobody stands: two views show a body there, the
  // six other cameras look at the place and see nobody.
  Scene::Walker phantom{{1.2, 0, 1.2}, {1.2, 0, 1.0}};
  phantom.only_cameras = {0, 1};
  Scene scene({{{-1, 0, 0}, {1, 0, 0}}, phantom}, 40);
  const TrackRun run = Track(scene, 40);
  EXPECT_EQ(run.appeared, 1);
  for (const auto& ids : run.id_of_walker) EXPECT_EQ(ids.count(1), 0u);
  // The test is what stops it: with it off, the two views make a person.
  PeopleTrackerConfig off;
  off.empty_view_share = 1.0;
  Scene again({{{-1, 0, 0}, {1, 0, 0}}, phantom}, 40);
  EXPECT_EQ(Track(again, 40, off).appeared, 2);
}

TEST(PeopleTracker, ASubjectThatTurnsOutAPhantomIsDropped) {
  // Two views agree on a body while the six others are covered by someone in front: a
  // person, as far as anyone can tell. From frame 20 on nothing covers the place in those
  // six, and they look at it and see nobody: what the two views made was a phantom (rays of
  // different people meeting). It is not seen from then on, and lost after drop_frames. A
  // phantom on four cameras, confirmed while people crowded the views, used to stay a
  // subject for as long as the two views kept agreeing.
  Scene::Walker phantom{{1.2, 0, 1.2}, {1.2, 0, 1.0}};
  phantom.only_cameras = {0, 1};
  phantom.hidden_by = 2.0f;
  phantom.hidden_until = 20;
  Scene scene({{{-1, 0, 0}, {1, 0, 0}}, phantom}, 60);
  const TrackRun run = Track(scene, 60);
  const PeopleTrackerConfig config;
  EXPECT_EQ(run.appeared, 2);
  EXPECT_EQ(run.lost, 1);
  EXPECT_EQ(run.id_of_walker[19].count(1), 1u);  // a subject while covered
  for (size_t f = 20; f < run.id_of_walker.size(); ++f) {
    EXPECT_EQ(run.id_of_walker[f].count(1), 0u) << "frame " << f;
    EXPECT_EQ(run.id_of_walker[f].count(0), 1u) << "frame " << f;  // the walker stays
  }
  EXPECT_LT(20 + config.drop_frames, 60);
}

TEST(PeopleTracker, SomeoneStandingBehindAPlaceDoesNotHideIt) {
  // Four cameras. Two views show a body at the centre; in the other two a performer covers
  // the place from behind it (1 m farther from the camera). Whoever stood at the centre would
  // hide them there, not the other way round: those views see the place empty, and what the
  // two views made is a phantom. (On four cameras such phantoms stood in the middle of four
  // performers, made of the views of those hidden behind the front ones.)
  Scene::Walker phantom{{0, 0, 0}, {0, 0, 0.1}};
  phantom.only_cameras = {0, 1};
  Scene scene({{{1.0, 0, 0}, {1.0, 0, 0.1}}, {{0, 0, 1.0}, {0.1, 0, 1.0}}, phantom}, 40,
              /*seed=*/1, test::TestRing(4, 5.0));
  const TrackRun run = Track(scene, 40);
  EXPECT_EQ(run.appeared, 2);
  for (const auto& ids : run.id_of_walker) EXPECT_EQ(ids.count(2), 0u);
  ExpectStableIds(run, 2, PeopleTrackerConfig{}.confirm_frames - 1);
}

// Four cameras and four people in a square, each `radius` from its centre on a camera's line of
// sight and facing the centre: every view shows one in front of the centre and one behind it.
// With bodies flat to the side, every keypoint's ray in each view crosses the vertical line
// through the centre, at the same height in all four: the four behind make a body there (so
// do the four in front), cheaper to pair at the start than some real pairs, before anyone is
// tracked. (On four cameras the detections of people hidden behind others met so, and became
// a fifth subject.) `centre`: someone really stands at the centre, in front of the one
// behind in every view; each detection of theirs lies where the one behind would be seen,
// but that one has a detection of their own there.
TrackRun SquareAroundTheCentre(bool centre, PeopleTrackerConfig config = {}, double radius = 1.1) {
  const Rig rig = test::TestRing(4, 5.0);
  std::vector<Scene::Walker> people;
  for (const Camera& camera : rig.cameras) {
    const Eigen::Vector3d at = -(camera.Rotation().transpose() * camera.translation_m);
    const Eigen::Vector3d away = -Eigen::Vector3d(at.x(), 0, at.z()).normalized() * radius;
    people.emplace_back(away, away);
    people.back().heading_rad = std::atan2(away.x(), away.z());
    people.back().flat = true;
  }
  if (centre) {
    // Smaller (5 / 6.1, about the cameras' height) and flat: in each view it lines up with the
    // one behind, whose detection lies within the gate of it.
    people.emplace_back(Eigen::Vector3d(0, 0, 0), Eigen::Vector3d(0, 0, 0));
    people.back().flat = true;
    people.back().scale = 5.0 / 6.1;
  }
  Scene scene(people, 40, /*seed=*/1, rig);
  return Track(scene, 40, config);
}

TEST(PeopleTracker, APlaceWhoseEveryDetectionIsSomeoneElsesIsNobody) {
  const TrackRun run = SquareAroundTheCentre(/*centre=*/false);
  EXPECT_EQ(run.appeared, 4);
  ExpectStableIds(run, 4, PeopleTrackerConfig{}.confirm_frames - 1);
  EXPECT_GT(run.stats.not_chosen, 0u);
  // Someone at the centre: each of their detections lines up with the one behind, who has
  // their own: a person.
  PeopleTrackerConfig config;
  config.max_subjects = 5;
  const TrackRun five = SquareAroundTheCentre(/*centre=*/true, config);
  EXPECT_EQ(five.appeared, 5);
  ExpectStableIds(five, 5, PeopleTrackerConfig{}.confirm_frames - 1);
}

TEST(PeopleTracker, PeopleWhoseRaysMeetWhereNobodyStandsAreChosenOverThePhantomThere) {
  // The square 1.5 m from its centre: the phantoms at the centre, each made of one detection
  // of everyone, are the cheapest pairs, and they meet in every view. Taken first, they left
  // each performer two views, and a person seen so from the start was not found in half the
  // frames. Four people explain the same detections as two phantoms and four people.
  const TrackRun run = SquareAroundTheCentre(/*centre=*/false, {}, /*radius=*/1.5);
  EXPECT_EQ(run.appeared, 4);
  ExpectStableIds(run, 4, 0);
  EXPECT_GT(run.stats.not_chosen, 0u);
}

TEST(PeopleTracker, SomeoneHiddenBehindOthersInMostViewsIsStillAPerson) {
  // The same two views, but in the other six someone in front covers the place.
  Scene::Walker hidden{{1.2, 0, 1.2}, {1.2, 0, 1.0}};
  hidden.only_cameras = {0, 1};
  hidden.hidden_by = 2.0f;
  Scene scene({{{-1, 0, 0}, {1, 0, 0}}, hidden}, 40);
  const TrackRun run = Track(scene, 40);
  EXPECT_EQ(run.appeared, 2);
  ExpectStableIds(run, 2, PeopleTrackerConfig{}.confirm_frames - 1);
}

TEST(PeopleTracker, SomeoneWellSeenIsASubjectAtOnceAndTheRestAfterConfirmFrames) {
  Scene::Walker two_views{{1.2, 0, 1.2}, {1.2, 0, 1.0}};
  two_views.only_cameras = {0, 1};
  two_views.hidden_by = 2.0f;
  Scene scene({{{-1, 0, 0}, {1, 0, 0}}, two_views}, 10);
  const TrackRun run = Track(scene, 10);
  const PeopleTrackerConfig config;
  EXPECT_EQ(run.id_of_walker[0].count(0), 1u);  // 8 views, none empty
  for (int f = 0; f < config.confirm_frames - 1; ++f) EXPECT_EQ(run.id_of_walker[f].count(1), 0u);
  EXPECT_EQ(run.id_of_walker[config.confirm_frames - 1].count(1), 1u);
  PeopleTrackerConfig never;
  never.confirm_views = 0;
  Scene again({{{-1, 0, 0}, {1, 0, 0}}}, 10);
  const TrackRun waited = Track(again, 10, never);
  EXPECT_EQ(waited.id_of_walker[config.confirm_frames - 2].count(0), 0u);
  EXPECT_EQ(waited.id_of_walker[config.confirm_frames - 1].count(0), 1u);
}

// Walker 0's keypoint k as views 0 and 1 alone see it: where `at` projects there, missing
// in the other views. Hidden: missing in every view.
void SeenByTwoViewsAt(const Rig& rig, int k, const Eigen::Vector3d& at, FrameSet* set) {
  for (int c = 0; c < set->num_cameras(); ++c) {
    Keypoint2D& keypoint = set->views[c].person(0)[k];
    if (c > 1) {
      keypoint.confidence = 0;
      continue;
    }
    const Eigen::Vector2d px = ProjectPoint(rig.cameras[c], at);
    keypoint.x = static_cast<float>(px.x());
    keypoint.y = static_cast<float>(px.y());
  }
}
void Hidden(int k, FrameSet* set) {
  for (int c = 0; c < set->num_cameras(); ++c) set->views[c].person(0)[k].confidence = 0;
}

TEST(PeopleTracker, AKeypointTwoViewsPlaceFarFromTheBodyIsDropped) {
  // Cameras 0 and 1 put walker 0's left small toe where two stray rays meet, 2 m away;
  // the other views do not see it.
  Scene scene({{{-0.5, 0, 0}, {-0.3, 0, 0}}}, 20);
  Triangulator triangulator(scene.rig(), Halpe26());
  PeopleTracker tracker(&triangulator, kFps, {});
  std::vector<std::vector<int>> who;
  const int toe = Halpe26().Find("left_small_toe");
  for (int f = 0; f < 20; ++f) {
    FrameSet set = scene.Frame(f, false, &who);
    SeenByTwoViewsAt(scene.rig(), toe, scene.Truth(0, f)[toe] + Eigen::Vector3d(2.0, 0, 0), &set);
    tracker.Update(set);
    ASSERT_EQ(tracker.subjects().size(), 1u) << "frame " << f;
    const TrackedSubject& s = tracker.subjects()[0];
    ASSERT_TRUE(s.seen);
    EXPECT_FALSE(s.keypoints.keypoints[toe].valid()) << "frame " << f;
    EXPECT_GE(s.keypoints.num_valid(), 25) << "frame " << f;
  }
}

// A frame that lost both hips leaves the next one's prediction without hips; the hips it last
// saw are held for it, so hips that two views then place on a neighbour 0.7 m away (further
// than the jump a frame allows) are dropped, not taken: they would carry the subject over.
TEST(PeopleTracker, HipsLostForAFrameAreHeldForTheJumpCheck) {
  Scene scene({{{-0.5, 0, 0}, {-0.3, 0, 0}}}, 20);
  Triangulator triangulator(scene.rig(), Halpe26());
  PeopleTracker tracker(&triangulator, kFps, {});
  std::vector<std::vector<int>> who;
  const int hips[2] = {Halpe26().Find("left_hip"), Halpe26().Find("right_hip")};
  for (int f = 0; f < 14; ++f) {
    FrameSet set = scene.Frame(f, false, &who);
    // Frame 10: no view sees the hips; 11: only views 0 and 1 do, where a neighbour's are.
    for (int h : hips) {
      if (f == 10) Hidden(h, &set);
      if (f == 11)
        SeenByTwoViewsAt(scene.rig(), h, scene.Truth(0, f)[h] + Eigen::Vector3d(0.7, 0, 0), &set);
    }
    tracker.Update(set);
    ASSERT_EQ(tracker.subjects().size(), 1u) << "frame " << f;
    const TrackedSubject& s = tracker.subjects()[0];
    ASSERT_TRUE(s.seen) << "frame " << f;
    for (int h : hips) {
      if (f == 10 || f == 11) {
        EXPECT_FALSE(s.keypoints.keypoints[h].valid()) << "frame " << f;
      } else {
        ASSERT_TRUE(s.keypoints.keypoints[h].valid()) << "frame " << f;
        EXPECT_LT((s.keypoints.keypoints[h].position_m - scene.Truth(0, f)[h]).norm(), 0.05);
      }
    }
  }
}

TEST(PeopleTracker, AHipTriangulatedFarFromTheOtherIsDropped) {
  // The right hip is lost for two frames (longer than it is held), then two views see it
  // 1.3 m to the side, where their rays meet: within a body's reach of the keypoints' median,
  // and with no hip of the last frame to jump from. Taken, it moved the centre 0.65 m and the
  // velocity sent the next prediction away from the performer (an identity switch in a crowd
  // on four cameras). No two hips lie that far apart.
  Scene scene({{{-0.5, 0, 0}, {-0.3, 0, 0}}}, 24);
  Triangulator triangulator(scene.rig(), Halpe26());
  PeopleTracker tracker(&triangulator, kFps, {});
  std::vector<std::vector<int>> who;
  const int right_hip = Halpe26().Find("right_hip");
  for (int f = 0; f < 18; ++f) {
    FrameSet set = scene.Frame(f, false, &who);
    if (f == 10 || f == 11) Hidden(right_hip, &set);
    if (f == 12) {
      const Eigen::Vector3d aside = scene.Truth(0, f)[right_hip] + Eigen::Vector3d(1.3, 0, 0);
      SeenByTwoViewsAt(scene.rig(), right_hip, aside, &set);
    }
    tracker.Update(set);
    ASSERT_EQ(tracker.subjects().size(), 1u) << "frame " << f;
    const TrackedSubject& s = tracker.subjects()[0];
    EXPECT_EQ(s.id, 1) << "frame " << f;
    ASSERT_TRUE(s.seen) << "frame " << f;
    const Keypoint3D& hip = s.keypoints.keypoints[right_hip];
    if (f >= 10 && f <= 12) {
      EXPECT_FALSE(hip.valid()) << "frame " << f;
    } else {
      ASSERT_TRUE(hip.valid()) << "frame " << f;
      EXPECT_LT((hip.position_m - scene.Truth(0, f)[right_hip]).norm(), 0.05) << "frame " << f;
    }
  }
}

TEST(PeopleTracker, AFrameOfTheLowerBodyOnlyDoesNotSendThePredictionAway) {
  // Frame 10 sees only the 8 lowest keypoints (no hips): its centre, their centroid, is 0.6 m
  // below the hips'. Taken as the body's step, that jump sent the next prediction out of the
  // gate, and the performer came back as someone new; the keypoints seen in both frames say
  // the body hardly moved.
  Scene scene({{{-0.5, 0, 0}, {-0.3, 0, 0}}}, 24);
  Triangulator triangulator(scene.rig(), Halpe26());
  PeopleTracker tracker(&triangulator, kFps, {});
  std::vector<std::vector<int>> who;
  for (int f = 0; f < 18; ++f) {
    FrameSet set = scene.Frame(f, false, &who);
    if (f == 10)
      for (int k = 0; k < 18; ++k) Hidden(k, &set);
    tracker.Update(set);
    ASSERT_EQ(tracker.subjects().size(), 1u) << "frame " << f;
    EXPECT_EQ(tracker.subjects()[0].id, 1) << "frame " << f;
    EXPECT_TRUE(tracker.subjects()[0].seen) << "frame " << f;
  }
  EXPECT_EQ(tracker.stats().candidates, 1u);
}

TEST(PeopleTracker, MorePeopleThanMaxSubjectsKeepsTheTrackedOnesAndCountsTheRest) {
  Scene::Walker late{{1.5, 0, 1.5}, {1.5, 0, 0.5}};
  late.first = 10;  // comes in after the first two are subjects
  Scene scene({{{-1, 0, 0}, {1, 0, 0}}, {{0, 0, -1.2}, {0, 0, 1.2}}, late}, 50);
  PeopleTrackerConfig config;
  config.max_subjects = 2;
  const TrackRun run = Track(scene, 50, config);
  EXPECT_EQ(run.appeared, 2);
  EXPECT_EQ(run.id_of_walker.back().count(2), 0u);  // the third is not a subject
  EXPECT_EQ(run.id_of_walker.back().size(), 2u);
  EXPECT_GT(run.stats.over_max_subjects, 20u);
  EXPECT_EQ(run.stats.candidates, 3u);  // the third waited as one tentative track
}

TEST(PeopleTracker, AFlickeringPersonIsNotCreatedAndDroppedAtTheFlickerRate) {
  Scene::Walker flickering{{-1, 0, 0.5}, {1, 0, 0.5}};
  flickering.flicker = true;  // in no view on every other frame
  Scene scene({flickering, {{0, 0, -1.2}, {0.5, 0, -1.2}}}, 80);
  const TrackRun run = Track(scene, 80);
  EXPECT_EQ(run.appeared, 2);
  EXPECT_EQ(run.lost, 0);
  int seen = 0;
  for (const auto& ids : run.id_of_walker) seen += ids.count(0);
  EXPECT_GE(seen, 80 / 2 - 10);  // followed on the frames it is there
}

TEST(PeopleTracker, SomeoneBackWithinAFewSecondsNearWhereTheyWereLostKeepsTheirId) {
  // Walker 0 leaves every view for 1 s (30 frames, longer than drop_frames) and comes back
  // 0.3 m on; walker 2 first appears far from anyone lost, late: a new id.
  Scene::Walker away{{-1, 0, 0}, {-0.7, 0, 0}};
  Scene::Walker second_part = away;
  away.last = 19;
  second_part.first = 50;
  Scene::Walker newcomer{{1.8, 0, 1.8}, {1.8, 0, 1.4}};
  newcomer.first = 60;
  Scene scene({away, {{0.5, 0, -1.5}, {0.5, 0, 1.5}}, newcomer, second_part}, 100);
  const TrackRun run = Track(scene, 100);
  const int first_id = run.id_of_walker[10].at(0);
  EXPECT_EQ(run.lost, 1);
  EXPECT_EQ(run.id_of_walker[30].count(0), 0u);
  ASSERT_EQ(run.id_of_walker[90].count(3), 1u);
  EXPECT_EQ(run.id_of_walker[90].at(3), first_id);  // walker 3 is walker 0 back
  ASSERT_EQ(run.id_of_walker[90].count(2), 1u);
  EXPECT_EQ(run.id_of_walker[90].at(2), 3);         // the newcomer: a third id
  EXPECT_EQ(run.stats.subjects_reacquired, 1u);
}

TEST(PeopleTracker, ALimbFromTheWrongPersonInOneViewDoesNotCorruptTheSubject) {
  Scene scene({{{-0.4, 0, 0}, {-0.4, 0, 0}}, {{0.4, 0, 0}, {0.4, 0, 0}}}, 30);
  Triangulator triangulator(scene.rig(), Halpe26());
  PeopleTracker tracker(&triangulator, kFps, {});
  std::vector<std::vector<int>> who;
  const std::vector<int> arm = {Halpe26().Find("left_shoulder"), Halpe26().Find("left_elbow"),
                                Halpe26().Find("left_wrist")};
  for (int f = 0; f < 30; ++f) {
    FrameSet set = scene.Frame(f, false, &who);
    if (f >= 10) {
      // Camera 3 gives walker 0's left arm walker 1's keypoints.
      CameraFrame2D& v = set.views[3];
      const int p0 = who[3][0] == 0 ? 0 : 1;
      for (int k : arm) v.person(p0)[k] = v.person(1 - p0)[k];
    }
    tracker.Update(set);
  }
  ASSERT_EQ(tracker.subjects().size(), 2u);
  for (const TrackedSubject& s : tracker.subjects()) {
    ASSERT_TRUE(s.seen);
    Eigen::Vector3d centre = Eigen::Vector3d::Zero();
    for (const Keypoint3D& k : s.keypoints.keypoints) centre += k.position_m / 26;
    const int walker = centre.x() < 0 ? 0 : 1;
    const std::vector<Eigen::Vector3d> truth = scene.Truth(walker, 29);
    for (int k : arm) {
      ASSERT_TRUE(s.keypoints.keypoints[k].valid());
      EXPECT_LT((s.keypoints.keypoints[k].position_m - truth[k]).norm(), 0.02);
    }
  }
}

TEST(PeopleTrackerConfig, ChecksItsFieldsByName) {
  auto message = [](auto edit) {
    PeopleTrackerConfig c;
    edit(c);
    try {
      c.Check();
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_NE(message([](auto& c) { c.max_subjects = 0; }).find("tracking.max_subjects"),
            std::string::npos);
  EXPECT_NE(message([](auto& c) { c.min_views = 1; }).find("tracking.min_views"),
            std::string::npos);
  EXPECT_NE(message([](auto& c) { c.gate_m = 0; }).find("tracking.gate_m"), std::string::npos);
  EXPECT_NE(message([](auto& c) { c.confirm_views = 1; }).find("tracking.confirm_views"),
            std::string::npos);
  EXPECT_NE(message([](auto& c) { c.empty_view_share = 0; }).find("tracking.empty_view_share"),
            std::string::npos);
  EXPECT_EQ(message([](auto&) {}), "");
}

}  // namespace
}  // namespace mocap
