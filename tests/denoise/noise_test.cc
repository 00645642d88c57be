#include "denoise/noise.h"

#include <gtest/gtest.h>

#include <cmath>
#include <map>

#include "ik/fk.h"
#include "ik/input_error.h"
#include "tests/denoise/test_clips.h"

namespace mocap {
namespace {

struct NoiseStats {
  std::vector<double> angle_std;       // per angle, deg
  std::vector<double> position_error;  // per skeleton joint, mean |x' - x| (cm)
  std::vector<double>
      bone_error;  // per skeleton joint, mean |bone' - bone| / |bone| (its bone from the parent)
  std::vector<double>
      relative_error;  // per feature joint, mean angle of E(c)^-1 * W_parent^-1 * W'_j (deg)
};

// Applies `kind` noise of `sigma` to every frame of `clip`, `repeats` times, and measures it.
NoiseStats Measure(const Bvh& clip, RandomNoiseKind kind, double sigma, int repeats) {
  const Skeleton& sk = clip.skeleton;
  const ChannelLayout layout = ChannelLayout::FromSkeleton(sk);
  const int na = layout.num_angles(), frames = clip.motion.num_frames;
  NoiseStats s;
  std::vector<double> sq(na, 0.0), pos(sk.num_joints(), 0.0), bone(sk.num_joints(), 0.0),
      rel(layout.num_joints(), 0.0);
  Rng rng(7);
  std::vector<double> clean(na), noisy(na), frame(sk.num_channels());
  WorldPose wc, wn;
  int64_t n = 0;
  for (int r = 0; r < repeats; ++r) {
    for (int t = 0; t < frames; ++t) {
      layout.AnglesFromFrame(clip.motion.frame(t), clean.data());
      noisy = clean;
      AddRandomNoise(layout, kind, sigma, noisy.data(), 1, rng);
      for (int a = 0; a < na; ++a) sq[a] += std::pow(WrapDeg(noisy[a] - clean[a]), 2);
      std::copy(clip.motion.frame(t), clip.motion.frame(t) + sk.num_channels(), frame.begin());
      ForwardKinematics(sk, frame.data(), &wc);
      layout.AnglesToFrame(noisy.data(), frame.data());
      ForwardKinematics(sk, frame.data(), &wn);
      for (int j = 0; j < sk.num_joints(); ++j) {
        pos[j] += (wn.position[j] - wc.position[j]).norm();
        const int p = sk.parent(j);
        if (p >= 0 && sk.offset(j).norm() > 1.0) {
          const Eigen::Vector3d b = wc.position[j] - wc.position[p],
                                bn = wn.position[j] - wn.position[p];
          bone[j] += (bn - b).norm() / b.norm();
        }
      }
      for (int f = 0; f < layout.num_joints(); ++f) {
        const int j = layout.joints[f], p = sk.parent(j);
        const Eigen::Vector3d c(clean[3 * f], clean[3 * f + 1], clean[3 * f + 2]);
        // The joint's noisy orientation relative to its CLEAN parent, against its clean local
        // rotation.
        const Eigen::Quaterniond relative = wc.orientation[p].conjugate() * wn.orientation[j];
        rel[f] += GeodesicDistanceDeg(relative, QuatFromEuler(c, layout.orders[f]));
      }
      ++n;
    }
  }
  for (double v : sq) s.angle_std.push_back(std::sqrt(v / n));
  for (double v : pos) s.position_error.push_back(v / n);
  for (double v : bone) s.bone_error.push_back(v / n);
  for (double v : rel) s.relative_error.push_back(v / n);
  return s;
}

double Mean(const std::vector<double>& v, const std::vector<int>& idx) {
  double s = 0;
  for (int i : idx) s += v[i];
  return s / idx.size();
}

std::vector<int> Find(const Skeleton& sk, const std::vector<std::string>& names) {
  std::vector<int> idx;
  for (const std::string& n : names) idx.push_back(sk.Find(n));
  return idx;
}

TEST(RandomNoise, NaiveHasSigmaPerAngleAndErrorsGrowTowardTheLeaves) {
  const Bvh& clip = test::WalkClip();
  const double sigma = 8.0;
  const NoiseStats s = Measure(clip, RandomNoiseKind::kNaive, sigma, 8);
  for (double std : s.angle_std) EXPECT_NEAR(std, sigma, 0.06 * sigma);
  const Skeleton& sk = clip.skeleton;
  // Bones near the root vs bones at the ends of the limbs: each bone inherits every
  // ancestor's rotation error, so its direction error grows with depth.
  const double near_root =
      Mean(s.bone_error, Find(sk, {"Spine", "Chest", "UpperLeg_L", "UpperLeg_R"}));
  const double leaves = Mean(s.bone_error, Find(sk, {"Hand_L", "Hand_R", "Toes_L", "Toes_R"}));
  EXPECT_GT(leaves, 1.6 * near_root);  // ~sqrt(depth): 6 levels below Hips vs 1-2
  EXPECT_GT(s.position_error[sk.Find("Hand_L")], 1.5 * s.position_error[sk.Find("UpperArm_L")]);
}

TEST(RandomNoise, CorrectedKeepsSigmaPerAngleAndErrorsDoNotGrowTowardTheLeaves) {
  const Bvh& clip = test::WalkClip();
  const double sigma = 8.0;
  const NoiseStats corrected = Measure(clip, RandomNoiseKind::kCorrected, sigma, 8);
  const NoiseStats naive = Measure(clip, RandomNoiseKind::kNaive, sigma, 8);
  const Skeleton& sk = clip.skeleton;
  const ChannelLayout layout = ChannelLayout::FromSkeleton(sk);
  // Per-angle standard deviation: sigma on average over the skeleton's angles.
  double sum = 0;
  for (double std : corrected.angle_std) sum += std * std;
  EXPECT_NEAR(std::sqrt(sum / corrected.angle_std.size()), sigma, 0.15 * sigma);
  // Spine, near gimbal lock, takes plain per-angle noise: sigma exactly.
  const int spine = static_cast<int>(std::find(layout.names.begin(), layout.names.end(), "Spine") -
                                     layout.names.begin());
  for (int k = 0; k < 3; ++k) EXPECT_NEAR(corrected.angle_std[3 * spine + k], sigma, 0.08 * sigma);
  // Each joint's error relative to its clean parent is its own draw: the same at every
  // depth (Chest, below the locked Spine, excepted), while naive noise accumulates it.
  std::vector<int> shallow, deep;
  for (int f = 0; f < layout.num_joints(); ++f) {
    const std::string& n = layout.names[f];
    if (n == "Chest" || n == "Spine") continue;
    int depth = 0;
    for (int p = layout.parent[f]; p >= 0; p = layout.parent[p]) ++depth;
    (depth <= 2 ? shallow : deep).push_back(f);
  }
  const double c_shallow = Mean(corrected.relative_error, shallow),
               c_deep = Mean(corrected.relative_error, deep);
  EXPECT_NEAR(c_deep / c_shallow, 1.0, 0.1);
  EXPECT_GT(Mean(naive.relative_error, deep), 1.5 * Mean(naive.relative_error, shallow));
  // So the 3D error a bone adds per unit length does not grow toward the leaves.
  const double near_root =
      Mean(corrected.bone_error, Find(sk, {"UpperLeg_L", "UpperLeg_R", "Neck", "Shoulder_L"}));
  const double leaves =
      Mean(corrected.bone_error, Find(sk, {"Hand_L", "Hand_R", "Toes_L", "Toes_R"}));
  EXPECT_LT(leaves, 1.25 * near_root);
  EXPECT_GT(leaves, 0.75 * near_root);
  // And the leaves' position error stays well below naive noise's.
  for (const char* leaf : {"Hand_L", "Hand_R", "Toes_L", "Toes_R", "Head"}) {
    EXPECT_LT(corrected.position_error[sk.Find(leaf)], 0.7 * naive.position_error[sk.Find(leaf)])
        << leaf;
  }
}

TEST(RandomNoise, NoneAndZeroSigmaLeaveAnglesAlone) {
  const Bvh& clip = test::TurnClip();
  const ChannelLayout layout = ChannelLayout::FromSkeleton(clip.skeleton);
  std::vector<double> angles(layout.num_angles()), copy;
  layout.AnglesFromFrame(clip.motion.frame(3), angles.data());
  copy = angles;
  Rng rng(1);
  AddRandomNoise(layout, RandomNoiseKind::kNone, 5.0, angles.data(), 1, rng);
  AddRandomNoise(layout, RandomNoiseKind::kCorrected, 0.0, angles.data(), 1, rng);
  EXPECT_EQ(angles, copy);
}

class SpikeTest : public ::testing::Test {
 protected:
  void SetUp() override {
    layout_ = ChannelLayout::FromSkeleton(test::WalkClip().skeleton);
    for (const Bvh* b : {&test::WalkClip(), &test::WaveClip(), &test::TurnClip()}) {
      std::vector<double> a(static_cast<size_t>(b->motion.num_frames) * layout_.num_angles());
      for (int t = 0; t < b->motion.num_frames; ++t)
        layout_.AnglesFromFrame(b->motion.frame(t), &a[t * layout_.num_angles()]);
      clips_.push_back(std::move(a));
    }
    for (size_t i = 0; i < clips_.size(); ++i) {
      donors_.push_back(
          {clips_[i].data(), static_cast<int>(clips_[i].size() / layout_.num_angles())});
    }
  }
  ChannelLayout layout_;
  std::vector<std::vector<double>> clips_;
  std::vector<AngleClip> donors_;
};

TEST_F(SpikeTest, CountsAndLengthsFollowTheirDistributions) {
  NoiseConfig config;
  const int na = layout_.num_angles();
  Rng rng(11);
  std::map<int, int> counts;
  constexpr int kBlocks = 4000;
  for (int b = 0; b < kBlocks; ++b) {
    std::vector<double> angles(clips_[0].begin(), clips_[0].begin() + 16 * na);
    ++counts[AddSpikes(layout_, config, donors_, 0, angles.data(), 16, 0, 16, nullptr, rng)];
  }
  ASSERT_EQ(counts.size(), 4u);  // 0, 1, 2, 3
  for (const auto& [k, n] : counts) {
    EXPECT_GE(k, 0);
    EXPECT_LE(k, 3);
    EXPECT_NEAR(n, kBlocks / 4.0, 0.1 * kBlocks / 4.0);
  }
  // Lengths: one spike starting at frame 0 of a long sequence; |N(0, 16)| has mean 16 sqrt(2/pi).
  config.max_spikes = 1;
  double length_sum = 0;
  int spikes = 0, min_length = 1000;
  for (int trial = 0; trial < 6000 && spikes < 2000; ++trial) {
    std::vector<double> angles(clips_[1].begin(), clips_[1].begin() + 150 * na);
    std::vector<uint8_t> mask(150 * na, 0);
    if (AddSpikes(layout_, config, donors_, 1, angles.data(), 150, 0, 1, mask.data(), rng) == 0)
      continue;
    int length = 0;
    for (int t = 0; t < 150; ++t) {
      bool any = false;
      for (int a = 0; a < na; ++a) any |= mask[t * na + a];
      length += any;
    }
    length_sum += length;
    min_length = std::min(min_length, length);
    ++spikes;
  }
  ASSERT_GT(spikes, 1000);
  EXPECT_NEAR(length_sum / spikes, 16.0 * std::sqrt(2.0 / 3.14159265358979), 0.8);
  EXPECT_GE(min_length, 1);
}

TEST_F(SpikeTest, ReplacesOneSubtreeWithAnotherMotionAndSparesTheHeading) {
  NoiseConfig config;
  config.max_spikes = 1;
  const int na = layout_.num_angles();
  Rng rng(5);
  int seen = 0;
  for (int trial = 0; trial < 400; ++trial) {
    std::vector<double> angles(clips_[0].begin(), clips_[0].begin() + 40 * na);
    std::vector<uint8_t> mask(40 * na, 0);
    if (!AddSpikes(layout_, config, donors_, 0, angles.data(), 40, 0, 16, mask.data(), rng))
      continue;
    ++seen;
    for (int t = 0; t < 40; ++t) {
      // Masked angles form one subtree: [3 j, 3 subtree_end[j]) for some joint j >= 1.
      int first = -1, last = -1;
      for (int a = 0; a < na; ++a) {
        if (mask[t * na + a]) {
          if (first < 0) first = a;
          last = a;
        } else {
          EXPECT_EQ(angles[t * na + a], clips_[0][t * na + a]);
        }
      }
      if (first < 0) continue;
      EXPECT_GE(first, 3) << "the topmost joint (heading) spiked";
      EXPECT_EQ(first % 3, 0);
      EXPECT_EQ(last + 1, 3 * layout_.subtree_end[first / 3]);
    }
  }
  EXPECT_GT(seen, 150);
}

TEST_F(SpikeTest, CorruptionIsDeterministicForASeed) {
  const NoiseConfig config = *NoiseConfig::FromPreset("paper");
  const int na = layout_.num_angles(), frames = 120;
  auto run = [&](uint64_t seed) {
    std::vector<double> angles(clips_[0].begin(), clips_[0].begin() + frames * na);
    std::vector<uint8_t> mask(frames * na, 0);
    Rng rng(seed);
    const NoiseRecord r =
        CorruptAngles(layout_, config, donors_, 0, angles.data(), frames, 0, mask.data(), rng);
    EXPECT_GE(r.sigma_deg, 0.0);
    EXPECT_LE(r.sigma_deg, config.sigma_max_deg);
    return std::make_pair(angles, mask);
  };
  EXPECT_EQ(run(3), run(3));
  EXPECT_NE(run(3).first, run(4).first);
}

TEST(NoiseConfig, PresetsAndChecks) {
  EXPECT_TRUE(NoiseConfig::FromPreset("paper")->spikes);
  EXPECT_FALSE(NoiseConfig::FromPreset("random")->spikes);
  EXPECT_EQ(NoiseConfig::FromPreset("random")->random, RandomNoiseKind::kCorrected);
  EXPECT_FALSE(NoiseConfig::FromPreset("loud"));
  NoiseConfig bad;
  bad.min_spike_frames = 0;
  EXPECT_THROW(bad.Check(), InputError);
  EXPECT_EQ(ParseRandomNoise("naive"), RandomNoiseKind::kNaive);
}

}  // namespace
}  // namespace mocap
