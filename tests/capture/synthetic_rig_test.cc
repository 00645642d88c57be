#include "capture/synthetic_rig.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <map>

#include "capture/frame_assembler.h"
#include "capture/triangulation.h"
#include "ik/bvh.h"
#include "ik/fk.h"
#include "ik/input_error.h"
#include "tests/capture/test_util.h"
#include "tests/ik/test_paths.h"

namespace mocap {
namespace {

SynthMotion Motion(const std::string& bvh) {
  return LoadSynthMotion(test::DataPath("bvh/" + bvh),
                         test::ShippedDataPath("keypoint_maps/bandai_namco_halpe26.yaml"));
}

SyntheticRig MakeRig(const SyntheticRigConfig& config, bool distractor = true) {
  std::optional<SynthMotion> other;
  if (distractor) other = Motion("bow_active_30f.bvh");
  return SyntheticRig(Motion("walk_turn_left_90f.bvh"), std::move(other), config);
}

FrameSet AsSet(const SynthFrame& f) {
  FrameSet set;
  set.frame_number = f.frame_number;
  set.views = f.views;
  set.present = f.delivered;
  set.num_present = 0;
  for (uint8_t d : f.delivered) set.num_present += d;
  return set;
}

TEST(SyntheticRig, AClipWithNoFramesIsRefusedNamingTheFile) {
  const std::string text = ReadFileText(test::DataPath("bvh/walk_turn_left_90f.bvh"));
  const std::string path = ::testing::TempDir() + "/rig_no_frames.bvh";
  { std::ofstream(path) << text.substr(0, text.find("Frames:")) << "Frames: 0\nFrame Time: 0.0333333\n"; }
  try {
    LoadSynthMotion(path, test::ShippedDataPath("keypoint_maps/bandai_namco_halpe26.yaml"));
    FAIL() << "accepted";
  } catch (const InputError& e) {
    EXPECT_EQ(e.source(), path);
    EXPECT_NE(std::string(e.what()).find("no frames"), std::string::npos) << e.what();
  }
}

TEST(SyntheticRig, BuildsARingLookingAtTheVolume) {
  SyntheticRigConfig config;
  config.ring.centre_m = Eigen::Vector3d(2.0, 0.0, -1.0);
  const SyntheticRig rig = MakeRig(config);
  ASSERT_EQ(rig.rig().size(), 8);
  EXPECT_EQ(rig.rig().cameras[0].name, "cam_01");
  EXPECT_EQ(rig.rig().cameras[7].name, "cam_08");
  EXPECT_GE(rig.radius_m(), 4.0);
  for (const Camera& c : rig.rig().cameras) {
    EXPECT_EQ(c.width, 1920);
    EXPECT_EQ(c.height, 1080);
    EXPECT_LT(c.distortion[0], 0.0);  // mild barrel
    EXPECT_GT(c.distortion[0], -0.2);
    const Eigen::Vector3d centre = c.Centre();
    EXPECT_NEAR(std::hypot(centre.x() - 2.0, centre.z() + 1.0), rig.radius_m(), 1e-9);
    // The volume centre (at the target height) projects to the principal point.
    const Eigen::Vector2d px = ProjectPoint(c, Eigen::Vector3d(2.0, 1.0, -1.0));
    EXPECT_NEAR(px.x(), c.cx, 1e-6);
    EXPECT_NEAR(px.y(), c.cy, 1e-6);
  }
}

TEST(SyntheticRig, PlacesTheSubjectsMeanRootAtTheVolumeCentre) {
  SyntheticRigConfig config;
  config.ring.centre_m = Eigen::Vector3d(0.5, 0.0, 0.25);
  config.noise = SynthNoiseConfig::None();
  config.loop = false;
  SyntheticRig rig = MakeRig(config);
  const Skeleton& s = rig.skeleton();
  const int hips = s.Find("Hips");
  const KeypointMap& map = rig.subject().map;
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  SynthFrame f;
  WorldPose world;
  std::vector<Eigen::Vector3d> keypoints;
  int n = 0;
  while (rig.Next(&f)) {
    ForwardKinematics(s, f.channels.data(), &world);
    mean += world.position[hips] * map.skeleton_unit_m;
    ++n;
    // The ground truth is self-consistent: FK of the channels gives the 3D keypoints.
    KeypointsFromPose(map, world, &keypoints);
    for (size_t k = 0; k < keypoints.size(); ++k)
      EXPECT_LT((keypoints[k] - f.keypoints_m[k]).norm(), 1e-9);
  }
  EXPECT_EQ(n, rig.clip_frames());
  mean /= n;
  EXPECT_NEAR(mean.x(), 0.5, 1e-9);
  EXPECT_NEAR(mean.z(), 0.25, 1e-9);
  EXPECT_GT(mean.y(), 0.8);  // the hips stay at hip height: only horizontal moves
}

TEST(SyntheticRig, ExactFramesTriangulateToTheGroundTruth) {
  SyntheticRigConfig config;
  config.noise = SynthNoiseConfig::None();
  SyntheticRig rig = MakeRig(config);
  Triangulator t(rig.rig(), rig.layout());
  SynthFrame f;
  KeypointFrame3D out;
  for (int i = 0; i < 30; ++i) {
    ASSERT_TRUE(rig.Next(&f));
    t.Triangulate(AsSet(f), &out);
    for (int k = 0; k < rig.layout().size(); ++k) {
      ASSERT_TRUE(out.keypoints[k].valid()) << k;
      EXPECT_LT((out.keypoints[k].position_m - f.keypoints_m[k]).norm(), 1e-4)
          << "frame " << i << " keypoint " << k;
    }
  }
}

void ExpectSameFrame(const SynthFrame& a, const SynthFrame& b) {
  ASSERT_EQ(a.views.size(), b.views.size());
  EXPECT_EQ(a.delivered, b.delivered);
  EXPECT_EQ(a.corruption, b.corruption);
  for (size_t c = 0; c < a.views.size(); ++c) {
    EXPECT_EQ(a.views[c].arrival_time_ns, b.views[c].arrival_time_ns);
    ASSERT_EQ(a.views[c].keypoints.size(), b.views[c].keypoints.size());
    for (size_t k = 0; k < a.views[c].keypoints.size(); ++k) {
      EXPECT_EQ(a.views[c].keypoints[k].x, b.views[c].keypoints[k].x);
      EXPECT_EQ(a.views[c].keypoints[k].y, b.views[c].keypoints[k].y);
      EXPECT_EQ(a.views[c].keypoints[k].confidence, b.views[c].keypoints[k].confidence);
    }
  }
}

TEST(SyntheticRig, SameSeedSameFramesOtherSeedOtherFrames) {
  SyntheticRigConfig config;
  config.seed = 1234;
  config.noise.spike_rate = 0.1;
  config.noise.swap_prob = 0.05;
  config.noise.distractor_visible = true;
  SyntheticRig a = MakeRig(config), b = MakeRig(config);
  config.seed = 1235;
  SyntheticRig c = MakeRig(config);
  SynthFrame fa, fb, fc;
  int differ = 0;
  for (int i = 0; i < 120; ++i) {  // past the end of the clip: looping
    ASSERT_TRUE(a.Next(&fa));
    ASSERT_TRUE(b.Next(&fb));
    ASSERT_TRUE(c.Next(&fc));
    ExpectSameFrame(fa, fb);
    differ += fa.views[0].keypoints[0].x != fc.views[0].keypoints[0].x;
  }
  EXPECT_GT(differ, 100);
}

TEST(SyntheticRig, AddingACameraLeavesTheOthersDrawsAlone) {
  SyntheticRigConfig config;
  config.seed = 99;
  config.noise.spike_rate = 0.0;
  config.noise.swap_prob = 0.05;
  config.noise.dropout_prob = 0.1;
  config.noise.frame_drop_prob = 0.1;
  SyntheticRig eight = MakeRig(config);
  config.ring.num_cameras = 9;
  SyntheticRig nine = MakeRig(config);
  SynthFrame f8, f9;
  const int K = eight.layout().size();
  int dropouts = 0;
  for (int i = 0; i < 60; ++i) {
    ASSERT_TRUE(eight.Next(&f8));
    ASSERT_TRUE(nine.Next(&f9));
    for (int c = 0; c < 8; ++c) {
      EXPECT_EQ(f8.delivered[c], f9.delivered[c]);
      EXPECT_EQ(f8.views[c].arrival_time_ns, f9.views[c].arrival_time_ns);
      for (int k = 0; k < K; ++k) {
        const uint8_t a = f8.corruption[c * K + k], b = f9.corruption[c * K + k];
        EXPECT_EQ(a & kSynthSwapped, b & kSynthSwapped);
        if (!((a | b) & kSynthOutOfImage)) {
          EXPECT_EQ(a & kSynthDropout, b & kSynthDropout);
        }
        dropouts += (a & kSynthDropout) != 0;
      }
    }
  }
  EXPECT_GT(dropouts, 100);
}

TEST(SyntheticRig, PixelNoiseGrowsWithDistanceAndConfidenceFollowsIt) {
  SyntheticRigConfig config = {};
  config.noise = SynthNoiseConfig::None();
  config.noise.pixel_sigma_px = 1.5;
  config.noise.sigma_spread = 0.4;
  SyntheticRig rig = MakeRig(config, false);
  SynthFrame f;
  double sum2 = 0.0;
  int n = 0;
  std::vector<std::pair<double, double>> confidence_error;  // (confidence, error / expected sigma)
  for (int i = 0; i < 90; ++i) {
    ASSERT_TRUE(rig.Next(&f));
    for (int c = 0; c < rig.rig().size(); ++c) {
      const Camera& cam = rig.rig().cameras[c];
      for (int k = 0; k < rig.layout().size(); ++k) {
        const Keypoint2D& kp = f.views[c].person(0)[k];
        if (!kp.detected()) continue;
        const Eigen::Vector3d q = cam.Rotation() * f.keypoints_m[k] + cam.translation_m;
        const double nominal = 1.5 * q.z() / rig.radius_m();
        const Eigen::Vector2d clean = ProjectPoint(cam, f.keypoints_m[k]);
        const Eigen::Vector2d e(kp.x - clean.x(), kp.y - clean.y());
        sum2 += e.squaredNorm() / (nominal * nominal);
        n += 2;
        confidence_error.emplace_back(kp.confidence, e.norm() / nominal);
      }
    }
  }
  // Per axis, error / (sigma * depth / radius) has variance E[exp(2 * 0.4 * N)] = exp(0.32).
  EXPECT_NEAR(std::sqrt(sum2 / n), std::exp(0.16), 0.03);
  // Low-confidence keypoints are the noisy ones.
  std::sort(confidence_error.begin(), confidence_error.end());
  const size_t half = confidence_error.size() / 2;
  double low = 0.0, high = 0.0;
  for (size_t i = 0; i < half; ++i) low += confidence_error[i].second;
  for (size_t i = half; i < confidence_error.size(); ++i) high += confidence_error[i].second;
  EXPECT_GT(low / half, 1.3 * high / (confidence_error.size() - half));
}

// Median confidence of the subject's detected keypoints over 30 frames at `noise_px`.
double MedianConfidence(double noise_px) {
  SyntheticRigConfig config = {};
  config.noise = SynthNoiseConfig::None();
  config.noise.pixel_sigma_px = noise_px;
  config.noise.sigma_spread = 0.3;
  SyntheticRig rig = MakeRig(config, false);
  SynthFrame f;
  std::vector<float> confidences;
  for (int i = 0; i < 30; ++i) {
    EXPECT_TRUE(rig.Next(&f));
    for (const CameraFrame2D& view : f.views)
      for (const Keypoint2D& kp : view.person(0))
        if (kp.detected()) confidences.push_back(kp.confidence);
  }
  std::nth_element(confidences.begin(), confidences.begin() + confidences.size() / 2,
                   confidences.end());
  return confidences[confidences.size() / 2];
}

TEST(SyntheticRig, ADetectorsUsualErrorReportsTheSameConfidenceAtAnyNoiseLevel) {
  // From 2 px up the confidence scale grows with the noise: an 8 px rig (a 4K image, say) is
  // as confident as a 2 px one, not all below the pipeline's min_confidence (0.3).
  const double at2 = MedianConfidence(2.0), at8 = MedianConfidence(8.0);
  EXPECT_GT(at2, 0.6);
  EXPECT_NEAR(at8, at2, 0.05);
  // Below 2 px the scale stays 3 px: less noise, more confidence.
  EXPECT_GT(MedianConfidence(1.0), at2 + 0.05);
  SynthNoiseConfig n;
  n.pixel_sigma_px = 8.0;
  EXPECT_DOUBLE_EQ(n.confidence_sigma(), 12.0);
  n.confidence_sigma_px = 3.0;  // set: used as it is
  EXPECT_DOUBLE_EQ(n.confidence_sigma(), 3.0);
}

TEST(SyntheticRig, DropoutsFrameDropsAndArrivalJitter) {
  SyntheticRigConfig config;
  config.noise = SynthNoiseConfig::None();
  config.noise.dropout_prob = 0.05;
  config.noise.frame_drop_prob = 0.02;
  config.noise.latency_ms = 8.0;
  config.noise.jitter_ms = 3.0;
  config.start_time_ns = 1'700'000'000'000'000'000;
  SyntheticRig rig = MakeRig(config, false);
  SynthFrame f;
  int64_t keypoints = 0, dropouts = 0, views = 0, drops = 0;
  double latency_sum = 0.0;
  for (int i = 0; i < 900; ++i) {
    ASSERT_TRUE(rig.Next(&f));
    EXPECT_EQ(f.frame_number, i);
    EXPECT_EQ(f.clip_frame, i % 90);
    EXPECT_EQ(f.capture_time_ns, config.start_time_ns + std::llround(i * rig.frame_time_s() * 1e9));
    for (int c = 0; c < 8; ++c) {
      ++views;
      drops += !f.delivered[c];
      const int64_t latency = f.views[c].arrival_time_ns - f.capture_time_ns;
      EXPECT_GE(latency, 0);
      latency_sum += latency * 1e-6;
      for (int k = 0; k < 26; ++k) {
        const uint8_t flags = f.corruption[c * 26 + k];
        if (flags & kSynthOutOfImage) continue;
        ++keypoints;
        dropouts += (flags & kSynthDropout) != 0;
        EXPECT_EQ(f.views[c].person(0)[k].detected(), !(flags & kSynthDropout));
      }
    }
  }
  EXPECT_NEAR(static_cast<double>(dropouts) / keypoints, 0.05, 0.005);
  EXPECT_NEAR(static_cast<double>(drops) / views, 0.02, 0.006);
  EXPECT_NEAR(latency_sum / views, 8.0, 0.2);
}

TEST(SyntheticRig, SwapsExchangeLeftAndRightInOneView) {
  SyntheticRigConfig config;
  config.noise = SynthNoiseConfig::None();
  config.noise.swap_prob = 0.05;
  SyntheticRig rig = MakeRig(config, false);
  const KeypointLayout& l = rig.layout();
  SynthFrame f;
  int swapped_views = 0;
  for (int i = 0; i < 300; ++i) {
    ASSERT_TRUE(rig.Next(&f));
    for (int c = 0; c < 8; ++c) {
      const auto [left, right] = l.left_right[0];
      if (!(f.corruption[c * 26 + left] & kSynthSwapped)) continue;
      ++swapped_views;
      const Keypoint2D& kp = f.views[c].person(0)[left];
      if (!kp.detected()) continue;
      const Eigen::Vector2d right_px = ProjectPoint(rig.rig().cameras[c], f.keypoints_m[right]);
      EXPECT_LT((Eigen::Vector2d(kp.x, kp.y) - right_px).norm(), 1e-3);
      for (int k = 0; k < 26; ++k) {
        EXPECT_EQ((f.corruption[c * 26 + k] & kSynthSwapped) != 0, l.Mirror(k) != k);
      }
    }
  }
  EXPECT_GT(swapped_views, 20);
}

TEST(SyntheticRig, SpikesTakeALimbFromTheDistractor) {
  SyntheticRigConfig config;
  config.noise = SynthNoiseConfig::None();
  config.noise.spike_rate = 0.02;
  SyntheticRig rig = MakeRig(config);
  SynthFrame f;
  const int K = 26;
  // Run lengths of the spike flag on the first keypoint of each limb in each view.
  std::vector<int> run(8 * K, 0);
  std::vector<int> runs;
  int spiked_keypoints = 0, moved = 0;
  for (int i = 0; i < 12000; ++i) {
    ASSERT_TRUE(rig.Next(&f));
    EXPECT_LE(f.active_spikes, 3);
    int views_with_spike = 0;
    for (int c = 0; c < 8; ++c) {
      bool any = false;
      for (int k = 0; k < K; ++k) {
        const bool spike = f.corruption[c * K + k] & kSynthSpike;
        any |= spike;
        if (spike) {
          ++run[c * K + k];
          ++spiked_keypoints;
          const Keypoint2D& kp = f.views[c].person(0)[k];
          if (kp.detected()) {  // the distractor's point: mostly far from the subject's
            const Eigen::Vector2d subject_px = ProjectPoint(rig.rig().cameras[c], f.keypoints_m[k]);
            moved += (Eigen::Vector2d(kp.x, kp.y) - subject_px).norm() > 20.0;
          }
        } else if (run[c * K + k] > 0) {
          if (k == Halpe26().Find("left_wrist")) runs.push_back(run[c * K + k]);
          run[c * K + k] = 0;
        }
      }
      views_with_spike += any;
    }
    EXPECT_LE(views_with_spike, 3 * 2);  // at most 3 spikes of at most 2 views each
  }
  ASSERT_GT(runs.size(), 30u);
  double mean = 0.0;
  for (int r : runs) mean += r;
  mean /= runs.size();
  // Durations |N(0, 16)|, at least one frame: mean 16 * sqrt(2 / pi) = 12.8 frames.
  EXPECT_NEAR(mean, 12.8, 2.5);
  // (Where the distractor stands behind the subject its limb can project onto the subject's.)
  EXPECT_GT(moved, 0.9 * spiked_keypoints);
}

TEST(SyntheticRig, VisibleDistractorIsASecondPerson) {
  SyntheticRigConfig config;
  config.noise = SynthNoiseConfig::None();
  config.noise.distractor_visible = true;
  SyntheticRig rig = MakeRig(config);
  SynthFrame f;
  ASSERT_TRUE(rig.Next(&f));
  for (const CameraFrame2D& v : f.views) {
    ASSERT_EQ(v.num_people, 2);
    EXPECT_EQ(v.track_ids, (std::vector<int32_t>{1, 2}));
  }
}

TEST(SyntheticRig, DistractorWalksBesideTheSubject) {
  SyntheticRigConfig config;
  config.noise = SynthNoiseConfig::None();
  config.noise.distractor_visible = true;
  SyntheticRig rig(Motion("walk_turn_left_90f.bvh"), Motion("walk_turn_left_90f.bvh"), config);
  Triangulator t(rig.rig(), rig.layout());
  const int mid_hip = rig.layout().Find("mid_hip");
  SynthFrame f;
  KeypointFrame3D out;
  for (int i = 0; i < 90; ++i) {
    ASSERT_TRUE(rig.Next(&f));
    FrameSet set = AsSet(f);
    for (CameraFrame2D& v : set.views) {  // keep only the distractor (person 1)
      for (int k = 0; k < rig.layout().size(); ++k) v.person(0)[k] = v.person(1)[k];
      v.Resize(&rig.layout(), 1);
    }
    t.Triangulate(set, &out);
    ASSERT_TRUE(out.keypoints[mid_hip].valid());
    Eigen::Vector3d d = out.keypoints[mid_hip].position_m - f.keypoints_m[mid_hip];
    d.y() = 0.0;
    EXPECT_NEAR(d.norm(), 1.5, 0.3) << "frame " << i;  // the default side offset, give or take the pose
  }
}

TEST(SyntheticRig, StopsAtTheEndUnlessLooping) {
  SyntheticRigConfig config;
  config.loop = false;
  SyntheticRig rig = MakeRig(config);
  SynthFrame f;
  int n = 0;
  while (rig.Next(&f)) ++n;
  EXPECT_EQ(n, 90);
  EXPECT_FALSE(rig.Next(&f));
}

TEST(SyntheticRig, DefaultPlaysTheBundledWalkForever) {
  SyntheticRig rig = SyntheticRig::Default(MOCAP_DATA_DIR);
  EXPECT_EQ(rig.layout().name, "HALPE_26");
  SynthFrame f;
  for (int i = 0; i < rig.clip_frames() + 5; ++i) ASSERT_TRUE(rig.Next(&f));
  EXPECT_EQ(f.clip_frame, 4);
  EXPECT_EQ(f.frame_number, rig.clip_frames() + 4);
}

// The live path end to end: views in arrival order (jitter, drops) -> assembler -> triangulator.
TEST(SyntheticRig, StreamAssemblesAndTriangulates) {
  SyntheticRigConfig config;
  config.seed = 5;
  config.noise.frame_drop_prob = 0.05;
  config.noise.jitter_ms = 12.0;  // enough to reorder frames now and then
  SyntheticRig rig = MakeRig(config);
  FrameAssemblerConfig ac;
  ac.num_cameras = rig.rig().size();
  ac.frame_period_ns = rig.frame_period_ns();
  FrameAssembler assembler(ac);
  Triangulator triangulator(rig.rig(), rig.layout());
  std::vector<std::pair<int64_t, CameraFrame2D>> in_flight;
  std::map<int64_t, std::vector<Eigen::Vector3d>> truth;
  SynthFrame f;
  FrameSet set;
  KeypointFrame3D out;
  int sets = 0, partial = 0, dropped_views = 0;
  double error_sum = 0.0;
  int errors = 0;
  auto pop_all = [&](int64_t now) {
    while (assembler.Pop(now, &set)) {
      ++sets;
      partial += !set.complete();
      triangulator.Triangulate(set, &out);
      const std::vector<Eigen::Vector3d>& t = truth.at(set.frame_number);
      for (size_t k = 0; k < t.size(); ++k) {
        if (!out.keypoints[k].valid()) continue;
        error_sum += (out.keypoints[k].position_m - t[k]).norm();
        ++errors;
      }
    }
  };
  for (int i = 0; i < 300; ++i) {
    ASSERT_TRUE(rig.Next(&f));
    truth[f.frame_number] = f.keypoints_m;
    for (int c = 0; c < rig.rig().size(); ++c) {
      if (f.delivered[c]) {
        in_flight.emplace_back(f.views[c].arrival_time_ns, f.views[c]);
      } else {
        ++dropped_views;
      }
    }
    // Deliver everything that arrived before the next frame's capture, in arrival order.
    std::sort(in_flight.begin(), in_flight.end(),
              [](const auto& a, const auto& b) { return a.first < b.first; });
    const int64_t next_capture = f.capture_time_ns + rig.frame_period_ns();
    size_t delivered = 0;
    for (; delivered < in_flight.size() && in_flight[delivered].first < next_capture; ++delivered) {
      assembler.Push(in_flight[delivered].second, in_flight[delivered].first);
      pop_all(in_flight[delivered].first);
    }
    in_flight.erase(in_flight.begin(), in_flight.begin() + delivered);
    pop_all(next_capture);
  }
  for (const auto& [arrival, view] : in_flight) assembler.Push(view, arrival);
  while (assembler.Flush(&set)) ++sets;
  const AssemblerStats& s = assembler.stats();
  EXPECT_GE(sets, 299);
  EXPECT_EQ(s.late + s.duplicate + s.overflow + s.invalid, 0u);
  EXPECT_GT(dropped_views, 60);
  EXPECT_GE(static_cast<int>(s.missing), dropped_views);  // every dropped view missing from its set
  EXPECT_GT(partial, 40);
  EXPECT_LT(error_sum / errors, 0.012);  // mean 3D error under 12 mm with the default noise
}

TEST(SyntheticRig, RejectsBadConfigurations) {
  SyntheticRigConfig config;
  config.noise.dropout_prob = 1.5;
  EXPECT_THROW(MakeRig(config), InputError);
  config = SyntheticRigConfig{};
  config.ring.num_cameras = 1;
  EXPECT_THROW(MakeRig(config), InputError);
}

}  // namespace
}  // namespace mocap
