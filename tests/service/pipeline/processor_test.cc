#include "service/pipeline/processor.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <map>
#include <random>
#include <set>

#include "capture/camera.h"
#include "capture/synthetic_rig.h"
#include "ik/fk.h"
#include "ik/keypoint_map.h"
#include "service/output/skeleton_wire.h"

namespace mocap {
namespace {

constexpr double kFps = 30.0;

// Performers playing the bundled walk (each from its own start frame) side by side in an
// 8-camera ring, filmed exactly (plus 1 px of noise), each view's detections in a new order
// every frame. Truth(p, f): performer p's 3D keypoints at frame f.
class PeopleScene {
 public:
  struct Performer {
    int start_frame = 0;
    Eigen::Vector3d place_m = Eigen::Vector3d::Zero();  // where its mean root sits
    int first = 0, last = 1 << 30;                      // frames it is in the volume
    double body_scale = 1.0;                            // the clip's body, this much bigger
  };

  explicit PeopleScene(std::vector<Performer> performers) : performers_(std::move(performers)) {
    motion_ = LoadSynthMotion(std::string(MOCAP_SOURCE_DIR) + "/data/" + kDefaultSynthClip,
                              std::string(MOCAP_SOURCE_DIR) + "/data/" + kDefaultSynthKeypointMap);
    RingRigConfig ring;
    ring.radius_m = 5.0;
    rig_ = MakeRingRig(ring);
    // The clip's mean root on the floor, to move it to each performer's place.
    const Motion& m = motion_.bvh.motion;
    WorldPose world;
    std::vector<Eigen::Vector3d> points;
    Eigen::Vector3d mean = Eigen::Vector3d::Zero();
    clip_.resize(m.num_frames);
    for (int f = 0; f < m.num_frames; ++f) {
      ForwardKinematics(motion_.bvh.skeleton, m.frame(f), &world);
      KeypointsFromPose(motion_.map, world, &clip_[f]);
      mean += world.position[0] * motion_.map.skeleton_unit_m / m.num_frames;
    }
    mean.y() = 0;
    clip_centre_m_ = mean;
  }

  const Rig& rig() const { return rig_; }
  const SynthMotion& motion() const { return motion_; }
  int num_performers() const { return static_cast<int>(performers_.size()); }
  bool InVolume(int p, int f) const { return f >= performers_[p].first && f <= performers_[p].last; }

  std::vector<Eigen::Vector3d> Truth(int p, int f) const {
    const int n = static_cast<int>(clip_.size());
    std::vector<Eigen::Vector3d> points = clip_[(performers_[p].start_frame + f) % n];
    for (Eigen::Vector3d& k : points)
      k = performers_[p].place_m + performers_[p].body_scale * (k - clip_centre_m_);
    return points;
  }

  // The camera events of frame f, one per camera, with the performers in a shuffled order.
  std::vector<InputEvent> Frame(int f) {
    const KeypointLayout& layout = *motion_.map.layout;
    const int K = layout.size();
    std::vector<InputEvent> events(rig_.size());
    std::normal_distribution<double> noise(0.0, 1.0);
    std::vector<Eigen::Vector2d> px;
    for (int c = 0; c < rig_.size(); ++c) {
      std::vector<int> order;
      for (int p = 0; p < num_performers(); ++p)
        if (InVolume(p, f)) order.push_back(p);
      std::shuffle(order.begin(), order.end(), rng_);
      InputEvent& e = events[c];
      e.kind = InputEvent::Kind::kCamera;
      e.arrival_ns = e.received_ns = static_cast<int64_t>(f * 1e9 / kFps) + 1000 * c;
      CameraFrame2D& view = e.camera;
      view.camera = c;
      view.frame_number = f;
      view.capture_time_ns = static_cast<int64_t>(f * 1e9 / kFps);
      view.arrival_time_ns = e.arrival_ns;
      view.Resize(&layout, static_cast<int>(order.size()));
      for (size_t i = 0; i < order.size(); ++i) {
        const std::vector<Eigen::Vector3d> truth = Truth(order[i], f);
        px.resize(truth.size());
        ProjectPoints(rig_.cameras[c], truth, px);
        for (int k = 0; k < K; ++k) {
          const bool ok = std::isfinite(px[k].x()) && std::isfinite(truth[k].x());
          view.person(static_cast<int>(i))[k] =
              ok ? Keypoint2D{static_cast<float>(px[k].x() + noise(rng_)),
                              static_cast<float>(px[k].y() + noise(rng_)), 0.9f}
                 : Keypoint2D{};
        }
        view.track_ids[i] = 0;
      }
    }
    return events;
  }

 private:
  std::vector<Performer> performers_;
  SynthMotion motion_;
  Rig rig_;
  std::vector<std::vector<Eigen::Vector3d>> clip_;
  Eigen::Vector3d clip_centre_m_ = Eigen::Vector3d::Zero();
  std::mt19937 rng_{7};
};

struct Published {
  std::vector<pb::Frame> frames;
  // In publication order: "skeleton:<name>", "appeared:<name>", "lost:<name>", "frame:<n>".
  std::vector<std::string> order;
  std::vector<pb::SkeletonDef> skeletons;  // in publication order
};

ProcessorSetup SceneSetup(PeopleScene& scene, int max_subjects, int lookahead, int threads,
                          bool fit_bones, const std::string& filter) {
  ProcessorSetup setup;
  setup.tracking.fit_bones = fit_bones;
  setup.skeleton = &scene.motion().bvh.skeleton;
  setup.unit_m = scene.motion().map.skeleton_unit_m;
  setup.fps = kFps;
  setup.filter.kind = filter;
  setup.filter.model = std::string(MOCAP_SOURCE_DIR) + "/models/default.pt";
  setup.filter.lookahead = lookahead;
  setup.rig = &scene.rig();
  setup.keypoint_map = &scene.motion().map;
  setup.tracking.max_subjects = max_subjects;
  setup.subject_threads = threads;
  setup.overlap_sets = true;  // as a replay as fast as it goes: a set's solves may run on
  setup.rest_channels.assign(scene.motion().bvh.motion.frame(0),
                             scene.motion().bvh.motion.frame(0) +
                                 scene.motion().bvh.skeleton.num_channels());
  return setup;
}

Published RunScene(PeopleScene& scene, int frames, int max_subjects, int lookahead = 4,
                    int threads = 0, bool fit_bones = true,
                    const std::string& filter = "butterworth") {
  const ProcessorSetup setup = SceneSetup(scene, max_subjects, lookahead, threads, fit_bones, filter);
  PipelineStatsCollector stats(8);
  Published out;
  Processor processor(
      setup, &stats, [] { return std::make_unique<OutputFrame>(); },
      [&](std::unique_ptr<OutputFrame> frame) {
        for (const pb::SkeletonDef& def : frame->skeletons) {
          out.order.push_back("skeleton:" + def.subject());
          out.skeletons.push_back(def);
        }
        for (const pb::SubjectEvent& e : frame->events)
          out.order.push_back(std::string(e.kind() == pb::SubjectEvent::APPEARED ? "appeared:" : "lost:") +
                              e.subject());
        out.order.push_back("frame:" + std::to_string(frame->frame.frame_number()));
        out.frames.push_back(frame->frame);
      });
  for (int f = 0; f < frames; ++f)
    for (const InputEvent& e : scene.Frame(f)) processor.Process(e, e.arrival_ns);
  processor.Flush();
  return out;
}

// Per frame and subject: the performer whose truth its forward-kinematics keypoints are
// nearest (mean distance), and that distance.
struct Identity {
  int performer = -1;
  double mean_error_m = 0;
};
Identity Identify(const PeopleScene& scene, const pb::SubjectPose& pose, int64_t f) {
  const Skeleton& skeleton = scene.motion().bvh.skeleton;
  static const pb::SkeletonDef def = SkeletonDefFromSkeleton(
      skeleton, "x", scene.motion().map.skeleton_unit_m, std::vector<std::string>(skeleton.num_joints()));
  LocalPose local;
  WorldPose world;
  EXPECT_TRUE(LocalPoseFromWire(skeleton, def, pose, 1.0 / scene.motion().map.skeleton_unit_m, &local));
  ForwardKinematics(skeleton, local, &world);
  std::vector<Eigen::Vector3d> points;
  KeypointsFromPose(scene.motion().map, world, &points);
  Identity best;
  best.mean_error_m = 1e9;
  for (int p = 0; p < scene.num_performers(); ++p) {
    if (!scene.InVolume(p, static_cast<int>(f))) continue;
    const std::vector<Eigen::Vector3d> truth = scene.Truth(p, static_cast<int>(f));
    double sum = 0;
    int n = 0;
    for (size_t k = 0; k < points.size(); ++k) {
      if (!std::isfinite(truth[k].x()) || !std::isfinite(points[k].x())) continue;
      sum += (points[k] - truth[k]).norm();
      ++n;
    }
    if (n > 0 && sum / n < best.mean_error_m) best = {p, sum / n};
  }
  return best;
}

// The model's noise gate reads each frame's own reprojection error, from the first frame on:
// a clean capture (1 px) comes out exactly as with no filter at all, start-up included (the
// gate used to read the ring's next slot, stale or empty, which let the network's output
// through for the first lookahead + 2 frames).
TEST(ProcessorFilter, TheModelsNoiseGateLeavesACleanCaptureAloneFromItsFirstFrame) {
  for (int lookahead : {0, 4}) {
    const std::vector<PeopleScene::Performer> one(1);
    PeopleScene none_scene(one), model_scene(one);
    const Published none = RunScene(none_scene, 30, 1, lookahead, 0, false, "none");
    const Published model = RunScene(model_scene, 30, 1, lookahead, 0, false, "model");
    ASSERT_EQ(model.frames.size(), none.frames.size());
    ASSERT_EQ(none.frames.size(), 30u);
    for (size_t f = 0; f < none.frames.size(); ++f) {
      ASSERT_EQ(none.frames[f].subjects_size(), 1) << "frame " << f;
      ASSERT_EQ(model.frames[f].subjects_size(), 1) << "frame " << f;
      const pb::SubjectPose& a = none.frames[f].subjects(0);
      const pb::SubjectPose& b = model.frames[f].subjects(0);
      ASSERT_GT(a.reprojection_error_px(), 0.0f);
      ASSERT_LT(a.reprojection_error_px(), 2.5f) << "a clean capture, below the gate";
      ASSERT_EQ(a.local_rotations_size(), b.local_rotations_size());
      for (int j = 0; j < a.local_rotations_size(); ++j) {
        const pb::Quat& p = a.local_rotations(j);
        const pb::Quat& q = b.local_rotations(j);
        const double dot = p.w() * q.w() + p.x() * q.x() + p.y() * q.y() + p.z() * q.z();
        EXPECT_NEAR(std::abs(dot), 1.0, 1e-6)
            << "L " << lookahead << ", frame " << f << ", joint " << j;
      }
      EXPECT_NEAR(a.root_translation_m().x(), b.root_translation_m().x(), 1e-6) << "frame " << f;
      EXPECT_NEAR(a.root_translation_m().z(), b.root_translation_m().z(), 1e-6) << "frame " << f;
    }
  }
}

TEST(ProcessorPeople, ThreePerformersBecomeThreeSubjectsThatKeepTheirNames) {
  PeopleScene scene({{0, {-1.3, 0, -0.6}}, {25, {1.3, 0, -0.6}}, {50, {0, 0, 1.4}}});
  const int frames = 60;
  const Published out = RunScene(scene, frames, 4);
  // Every frame goes out, in order, once.
  ASSERT_EQ(static_cast<int>(out.frames.size()), frames);
  for (int f = 0; f < frames; ++f) {
    EXPECT_EQ(out.frames[f].frame_number(), f);
    EXPECT_EQ(out.frames[f].sequence(), static_cast<uint64_t>(f + 1));
  }
  std::map<std::string, int> performer_of;
  for (const pb::Frame& frame : out.frames) {
    if (frame.frame_number() < 10) continue;  // confirmed by then
    ASSERT_EQ(frame.subjects_size(), 3) << "frame " << frame.frame_number();
    for (int i = 0; i < 3; ++i) {
      const pb::SubjectPose& pose = frame.subjects(i);
      EXPECT_EQ(pose.subject(), "subject_" + std::to_string(i + 1));
      if (pose.tracking() == pb::TRACKING_LOST) continue;
      const Identity who = Identify(scene, pose, frame.frame_number());
      EXPECT_LT(who.mean_error_m, 0.05) << pose.subject() << " frame " << frame.frame_number();
      auto [it, inserted] = performer_of.emplace(pose.subject(), who.performer);
      EXPECT_EQ(it->second, who.performer) << pose.subject() << " changed performer at frame "
                                           << frame.frame_number();
    }
  }
  std::set<int> performers;
  for (const auto& [name, p] : performer_of) performers.insert(p);
  EXPECT_EQ(performers.size(), 3u);
}

TEST(ProcessorPeople, ASubjectsSkeletonAndAppearanceComeBeforeItsFirstFrameAndItsLossAfterItsLast) {
  // Performer 1 walks out of the volume after frame 30.
  PeopleScene scene({{0, {-1.2, 0, 0}}, {30, {1.2, 0, 0.3}, 0, 30}});
  const Published out = RunScene(scene, 70, 4);
  const auto at = [&](const std::string& entry) {
    return std::find(out.order.begin(), out.order.end(), entry) - out.order.begin();
  };
  const auto first_frame_with = [&](const std::string& name) -> int64_t {
    for (const pb::Frame& f : out.frames)
      for (const pb::SubjectPose& p : f.subjects())
        if (p.subject() == name) return f.frame_number();
    return -1;
  };
  const auto last_frame_with = [&](const std::string& name) -> int64_t {
    int64_t last = -1;
    for (const pb::Frame& f : out.frames)
      for (const pb::SubjectPose& p : f.subjects())
        if (p.subject() == name) last = f.frame_number();
    return last;
  };
  for (const std::string name : {"subject_1", "subject_2"}) {
    const int64_t first = first_frame_with(name);
    ASSERT_GE(first, 0) << name;
    EXPECT_LT(at("skeleton:" + name), at("appeared:" + name));
    EXPECT_LT(at("appeared:" + name), at("frame:" + std::to_string(first)));
    if (first > 0) {
      EXPECT_GT(at("appeared:" + name), at("frame:" + std::to_string(first - 1)));
    }
  }
  // The subject that left: lost once, right after the last frame that carries it, which is
  // a few frames (drop_frames) after it left.
  const std::string gone = Identify(scene, out.frames[20].subjects(0), 20).performer == 1
                               ? "subject_1"
                               : "subject_2";
  const int64_t last = last_frame_with(gone);
  EXPECT_GE(last, 30);
  EXPECT_LE(last, 30 + TrackingConfig{}.drop_frames + 1);
  EXPECT_EQ(at("lost:" + gone), at("frame:" + std::to_string(last)) + 1);
  // In every frame from its first to its last, lost from when it left.
  for (const pb::Frame& f : out.frames) {
    if (f.frame_number() < first_frame_with(gone) || f.frame_number() > last) continue;
    bool carried = false;
    for (const pb::SubjectPose& p : f.subjects()) {
      if (p.subject() != gone) continue;
      carried = true;
      if (f.frame_number() > 31) {
        EXPECT_EQ(p.tracking(), pb::TRACKING_LOST) << f.frame_number();
      }
    }
    EXPECT_TRUE(carried) << "frame " << f.frame_number();
  }
  EXPECT_EQ(std::count(out.order.begin(), out.order.end(), "lost:" + gone), 1);
  const std::string stays = gone == "subject_1" ? "subject_2" : "subject_1";
  EXPECT_EQ(std::count(out.order.begin(), out.order.end(), "lost:" + stays), 0);
  EXPECT_EQ(last_frame_with(stays), 69);
}

TEST(ProcessorPeople, SubjectsSolvedSideBySideGiveTheFramesOfOneThread) {
  // With threads to spare a set's solves begin beside the last set's (each subject's once its
  // last one is done): someone who leaves, someone who comes in later and the bone fits
  // applied on the solving threads must still give the one thread's frames, in its order.
  const std::vector<PeopleScene::Performer> performers = {
      {0, {-1.3, 0, -0.6}}, {25, {1.3, 0, -0.6}, 0, 40}, {50, {0, 0, 1.4}, 20}};
  PeopleScene one_scene(performers);
  const Published one = RunScene(one_scene, 70, 4, 4, 1);
  ASSERT_EQ(one.frames.size(), 70u);
  const auto starting = [&](const std::string& prefix) {
    return std::count_if(one.order.begin(), one.order.end(),
                         [&](const std::string& o) { return o.rfind(prefix, 0) == 0; });
  };
  EXPECT_EQ(starting("appeared:"), 3);
  EXPECT_EQ(starting("lost:"), 1);
  // Each subject's first definition, then its first bone fit's (BoneFitPlan: after 1 s).
  EXPECT_EQ(starting("skeleton:"), 6);
  for (const int threads : {2, 3}) {
    PeopleScene scene(performers);
    const Published many = RunScene(scene, 70, 4, 4, threads);
    ASSERT_EQ(one.frames.size(), many.frames.size()) << threads << " threads";
    for (size_t i = 0; i < one.frames.size(); ++i) {
      pb::Frame a = one.frames[i], b = many.frames[i];
      a.clear_latency();
      b.clear_latency();
      EXPECT_EQ(a.SerializeAsString(), b.SerializeAsString())
          << "frame " << i << ", " << threads << " threads";
    }
    EXPECT_EQ(one.order, many.order) << threads << " threads";
    ASSERT_EQ(one.skeletons.size(), many.skeletons.size()) << threads << " threads";
    for (size_t i = 0; i < one.skeletons.size(); ++i)
      EXPECT_EQ(one.skeletons[i].SerializeAsString(), many.skeletons[i].SerializeAsString())
          << "definition " << i << ", " << threads << " threads";
  }
}

TEST(ProcessorPeople, ASetsSolvesGoOnUntilSettleOrTheNextSetsAssociation) {
  // With a thread to spare and overlap_sets a set's frame is out once its solves are finished:
  // by Settle, or by the next set once that is associated. With one thread or live (no
  // overlap_sets), before Process returns.
  for (const int threads : {1, 2, -2}) {
    PeopleScene scene({{0, {-1.3, 0, -0.6}}, {25, {1.3, 0, -0.6}}});
    ProcessorSetup setup = SceneSetup(scene, 4, /*lookahead=*/0, std::abs(threads), false, "none");
    setup.overlap_sets = threads > 0;
    PipelineStatsCollector stats(8);
    std::vector<int64_t> out;
    int most_subjects = 0;
    Processor processor(
        setup, &stats, [] { return std::make_unique<OutputFrame>(); },
        [&](std::unique_ptr<OutputFrame> frame) {
          out.push_back(frame->frame.frame_number());
          most_subjects = std::max(most_subjects, frame->frame.subjects_size());
        });
    for (int f = 0; f < 12; ++f) {
      const std::vector<InputEvent> events = scene.Frame(f);
      for (const InputEvent& e : events) processor.Process(e, e.arrival_ns);
      if (threads != 2) {
        EXPECT_TRUE(processor.settled());
        ASSERT_EQ(static_cast<int>(out.size()), f + 1) << "frame " << f;
        continue;
      }
      EXPECT_FALSE(processor.settled()) << "frame " << f;
      ASSERT_EQ(static_cast<int>(out.size()), f) << "frame " << f;
      if (f % 3 == 0) {
        processor.Settle();
        EXPECT_TRUE(processor.settled());
        ASSERT_EQ(static_cast<int>(out.size()), f + 1) << "frame " << f;
        // Settled is settled: nothing more goes out.
        processor.Settle();
        ASSERT_EQ(static_cast<int>(out.size()), f + 1) << "frame " << f;
      } else if (f % 3 == 1) {
        processor.Tick(events.back().arrival_ns);  // no time passes: it finishes them too
        ASSERT_EQ(static_cast<int>(out.size()), f + 1) << "frame " << f;
      }
      // Else the next set's Process finishes them: the check above, one frame on.
    }
    processor.Flush();
    EXPECT_EQ(out.size(), 12u);
    for (int f = 0; f < static_cast<int>(out.size()); ++f) EXPECT_EQ(out[f], f);
    EXPECT_EQ(most_subjects, 2) << "threads " << threads;
  }
}

TEST(ProcessorPeople, EachSubjectGetsItsOwnBoneLengthsInANewRevisionBeforeTheFramesSolvedOnThem) {
  // A small and a tall performer: each subject's fitted bones come out in proportion.
  PeopleScene scene({{0, {-1.2, 0, 0}, 0, 1 << 30, 0.8}, {30, {1.2, 0, 0.3}, 0, 1 << 30, 1.2}});
  const int frames = 160;
  const Published out = RunScene(scene, frames, 4);
  const pb::SkeletonDef base = SkeletonDefFromSkeleton(
      scene.motion().bvh.skeleton, "", scene.motion().map.skeleton_unit_m,
      std::vector<std::string>(scene.motion().bvh.skeleton.num_joints()));
  // Per subject: the revision of its latest definition, as a client sees them.
  std::map<std::string, uint32_t> revision;
  std::map<std::string, const pb::SkeletonDef*> latest;
  size_t next_def = 0;
  for (const std::string& entry : out.order) {
    if (entry.rfind("skeleton:", 0) == 0) {
      const pb::SkeletonDef& def = out.skeletons[next_def++];
      EXPECT_EQ(def.revision(), revision[def.subject()] + 1) << def.subject();
      revision[def.subject()] = def.revision();
      latest[def.subject()] = &def;
      continue;
    }
    if (entry.rfind("frame:", 0) != 0) continue;
    const pb::Frame& frame = out.frames[std::stoi(entry.substr(6))];
    for (const pb::SubjectPose& pose : frame.subjects())
      EXPECT_EQ(pose.skeleton_revision(), revision[pose.subject()])
          << pose.subject() << " frame " << frame.frame_number();
  }
  ASSERT_EQ(latest.size(), 2u);
  // Two fits each (after 0.5 s and 4 s of motion): revisions 2 and 3, bones scaled as the body.
  std::set<double> scales_found;
  for (const auto& [name, def] : latest) {
    EXPECT_EQ(def->revision(), 3u) << name;
    // The median over the bones fitted (those no keypoint measures keep their length).
    std::vector<double> ratios;
    for (int j = 1; j < def->rest_offsets_m_size(); ++j) {
      const pb::Vec3& a = def->rest_offsets_m(j);
      const pb::Vec3& b = base.rest_offsets_m(j);
      const double length = std::sqrt(b.x() * b.x() + b.y() * b.y() + b.z() * b.z());
      const double ratio = std::sqrt(a.x() * a.x() + a.y() * a.y() + a.z() * a.z()) / length;
      if (length > 0.05 && std::abs(ratio - 1.0) > 1e-9) ratios.push_back(ratio);
    }
    ASSERT_GT(ratios.size(), 5u);
    std::nth_element(ratios.begin(), ratios.begin() + ratios.size() / 2, ratios.end());
    scales_found.insert(ratios[ratios.size() / 2]);
  }
  EXPECT_NEAR(*scales_found.begin(), 0.8, 0.06);
  EXPECT_NEAR(*scales_found.rbegin(), 1.2, 0.06);
  // Off: the skeleton's own bones throughout.
  PeopleScene again({{0, {-1.2, 0, 0}, 0, 1 << 30, 0.8}, {30, {1.2, 0, 0.3}, 0, 1 << 30, 1.2}});
  const Published unfitted = RunScene(again, 60, 4, 4, 0, /*fit_bones=*/false);
  for (const pb::SkeletonDef& def : unfitted.skeletons) EXPECT_EQ(def.revision(), 1u);
}

TEST(ProcessorPeople, ASubjectBackUnderItsNameGetsTheNextRevision) {
  // Performer 1 leaves after frame 40 and is back at frame 70, near where it was lost.
  PeopleScene scene({{0, {-1.4, 0, -0.8}}, {30, {1.2, 0, 0.3}, 0, 40}, {30, {1.2, 0, 0.3}, 70}});
  const Published out = RunScene(scene, 110, 4);
  std::map<std::string, std::vector<uint32_t>> revisions;
  for (const pb::SkeletonDef& def : out.skeletons) revisions[def.subject()].push_back(def.revision());
  // One name each: the one who came back has its old name, and its definitions count on.
  ASSERT_EQ(revisions.size(), 2u);
  const auto lost = std::find_if(out.order.begin(), out.order.end(),
                                 [](const std::string& e) { return e.rfind("lost:", 0) == 0; });
  ASSERT_NE(lost, out.order.end());
  const std::string back = lost->substr(5);
  EXPECT_EQ(std::count(out.order.begin(), out.order.end(), "appeared:" + back), 2);
  EXPECT_GE(revisions[back].size(), 2u);
  for (const auto& [name, list] : revisions)
    for (size_t i = 0; i < list.size(); ++i) EXPECT_EQ(list[i], i + 1) << name;
}

TEST(ProcessorPeople, OneSubjectModeNamesItsSubjectAndAnnouncesNothing) {
  PeopleScene scene({{0, {0, 0, 0}}});
  const Published out = RunScene(scene, 20, 1);
  ASSERT_EQ(out.frames.size(), 20u);
  for (const pb::Frame& f : out.frames) {
    ASSERT_EQ(f.subjects_size(), 1);
    EXPECT_EQ(f.subjects(0).subject(), "actor");
  }
  for (const std::string& entry : out.order) EXPECT_EQ(entry.rfind("frame:", 0), 0u) << entry;
}

// A camera frame that comes twice (a detector resending it) is dropped, and counted: in the
// stats every camera frame is accepted, late, a duplicate or without room for its set.
TEST(ProcessorStats, ACameraFrameSentTwiceIsCountedAsADuplicate) {
  for (const int max_subjects : {1, 4}) {
    PeopleScene scene({{0, {0, 0, 0}}});
    const ProcessorSetup setup = SceneSetup(scene, max_subjects, 0, 1, false, "none");
    PipelineStatsCollector stats(8);
    int frames = 0;
    Processor processor(
        setup, &stats, [] { return std::make_unique<OutputFrame>(); },
        [&](std::unique_ptr<OutputFrame>) { ++frames; });
    for (int f = 0; f < 3; ++f) {
      const std::vector<InputEvent> events = scene.Frame(f);
      // Camera 0's frame twice, before the set is whole.
      processor.Process(events[0], events[0].arrival_ns);
      processor.Process(events[0], events[0].arrival_ns);
      for (size_t c = 1; c < events.size(); ++c) processor.Process(events[c], events[c].arrival_ns);
    }
    processor.Flush();
    EXPECT_EQ(frames, 3) << max_subjects;
    EXPECT_EQ(stats.camera_frames.load(), 24u) << max_subjects;
    const pb::PipelineStats s = stats.Stats(0);
    EXPECT_EQ(s.duplicate_frames(), 3u) << max_subjects;
    EXPECT_EQ(s.overflow_frames(), 0u) << max_subjects;
    EXPECT_EQ(s.frames_in() + s.late_frames() + s.duplicate_frames() + s.overflow_frames(), 27u);
  }
}

}  // namespace
}  // namespace mocap
