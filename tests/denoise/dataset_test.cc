#include "denoise/dataset.h"

#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <fstream>

#include "ik/bvh.h"
#include "ik/input_error.h"
#include "ik/rotation.h"
#include "tests/denoise/test_clips.h"

namespace mocap {
namespace {

TEST(Split, ByFileNameIsStableAndRoughlyEightyTenTen) {
  // Fixed points: changing the hash would silently move files between splits.
  EXPECT_EQ(SplitOfFile("/any/dir/dataset-2_wave-both-hands_active_026.bvh"), Split::kTest);
  EXPECT_EQ(SplitOfFile("dataset-1_walk_normal_001.bvh"), Split::kTrain);
  int counts[3] = {0, 0, 0};
  for (int i = 0; i < 3000; ++i)
    ++counts[static_cast<int>(SplitOfFile("clip_" + std::to_string(i) + ".bvh"))];
  EXPECT_NEAR(counts[static_cast<int>(Split::kTrain)], 2400, 120);
  EXPECT_NEAR(counts[static_cast<int>(Split::kDev)], 300, 60);
  EXPECT_NEAR(counts[static_cast<int>(Split::kTest)], 300, 60);
  EXPECT_EQ(ParseSplit("dev"), Split::kDev);
}

TEST(Split, StyleIsReadFromTheDatasetsNaming) {
  EXPECT_EQ(StyleOfFile("/d/dataset-2_walk_elderly_004.bvh"), "dataset-2_elderly");
  EXPECT_EQ(StyleOfFile("dataset-2_wave-both-hands_active_026.bvh"), "dataset-2_active");
  EXPECT_EQ(StyleOfFile("dataset-1_walk-turn-left_proud_001.bvh"), "dataset-1_proud");
  // Not <set>_<motion>_<style>_<take>.bvh: no style.
  EXPECT_EQ(StyleOfFile("walk.bvh"), "");
  EXPECT_EQ(StyleOfFile("tiny_walk_001.bvh"), "");            // three fields
  EXPECT_EQ(StyleOfFile("a_walk_proud_take.bvh"), "");        // the take is not a number
  EXPECT_EQ(StyleOfFile("a_walk__001.bvh"), "");              // empty style
  EXPECT_EQ(StyleOfFile("dataset-1_walk_proud_001.txt"), "");  // not BVH
}

TEST(Split, ByStyleHoldsWholeStylesOutAndKeepsTheHashForTheRest) {
  const SplitScheme scheme;  // the default: style, dataset-1 childish and proud, dataset-2 elderly
  ASSERT_EQ(scheme.rule, SplitRule::kStyle);
  // Every take of a held-out style is dev, whatever its hash says.
  for (int take = 1; take <= 40; ++take) {
    char name[64];
    std::snprintf(name, sizeof(name), "dataset-2_run_elderly_%03d.bvh", take);
    EXPECT_EQ(SplitOfFile(name, scheme), Split::kDev) << name;
    std::snprintf(name, sizeof(name), "dataset-1_bow_proud_%03d.bvh", take);
    EXPECT_EQ(SplitOfFile(name, scheme), Split::kDev) << name;
  }
  // dataset-2 has no childish or proud; dataset-1's "active" is not dataset-2's elderly.
  int counts[3] = {0, 0, 0};
  for (int take = 1; take <= 3000; ++take) {
    const std::string name = "dataset-2_walk_active_" + std::to_string(take) + ".bvh";
    const Split by_style = SplitOfFile(name, scheme);
    ++counts[static_cast<int>(by_style)];
    // Seen styles: the hash's dev and test files become test (memory), the rest train.
    const Split by_file = SplitOfFile(name, SplitScheme{SplitRule::kFile, {}});
    EXPECT_EQ(by_style, by_file == Split::kTrain ? Split::kTrain : Split::kTest) << name;
  }
  EXPECT_EQ(counts[static_cast<int>(Split::kDev)], 0);
  EXPECT_NEAR(counts[static_cast<int>(Split::kTest)], 600, 90);
  // A name without a style keeps the file hash.
  for (int i = 0; i < 200; ++i) {
    const std::string name = "clip_" + std::to_string(i) + ".bvh";
    EXPECT_EQ(SplitOfFile(name, scheme), SplitOfFile(name, SplitScheme{SplitRule::kFile, {}}));
  }
  // A bare style holds it out in every set.
  const SplitScheme bare{SplitRule::kStyle, {"active"}};
  EXPECT_EQ(SplitOfFile("dataset-1_bow_active_001.bvh", bare), Split::kDev);
  EXPECT_EQ(SplitOfFile("dataset-2_walk_active_001.bvh", bare), Split::kDev);
  EXPECT_NE(SplitOfFile("dataset-2_run_elderly_001.bvh", bare), Split::kDev);
  EXPECT_EQ(ParseSplitRule("style"), SplitRule::kStyle);
  EXPECT_EQ(ParseSplitRule("file"), SplitRule::kFile);
  EXPECT_FALSE(ParseSplitRule("hash").has_value());
  EXPECT_EQ(scheme.Describe(),
            "style (held out: dataset-1_childish, dataset-1_proud, dataset-2_elderly)");
}

TEST(Split, SplitFilesListsEachFileInExactlyOneSplit) {
  const std::string dir = ::testing::TempDir() + "/split_by_style";
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  std::vector<std::string> names;
  for (const char* style : {"proud", "normal", "angry"}) {
    for (int take = 1; take <= 30; ++take) {
      char name[64];
      std::snprintf(name, sizeof(name), "dataset-1_kick_%s_%03d.bvh", style, take);
      std::ofstream(dir + "/" + name) << "not read by SplitFiles\n";
      names.push_back(name);
    }
  }
  const SplitScheme scheme;
  size_t total = 0;
  for (Split split : {Split::kTrain, Split::kDev, Split::kTest}) {
    const std::vector<std::string> files = SplitFiles(dir, split, 0, scheme);
    total += files.size();
    for (const std::string& f : files) {
      const bool proud = f.find("_proud_") != std::string::npos;
      EXPECT_EQ(proud, split == Split::kDev) << f << " in " << SplitName(split);
    }
  }
  EXPECT_EQ(total, names.size());
  EXPECT_EQ(SplitFiles(dir, Split::kDev, 0, scheme).size(), 30u);
}

TEST(MotionSet, LoadRefusesFilesOfAnotherSkeletonNamingThem) {
  // tests/data/bvh holds the shared skeleton's clips and the 3-joint tiny.bvh.
  try {
    MotionSet::Load(test::DataPath("bvh"), std::nullopt);
    FAIL() << "expected an InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(".bvh"), std::string::npos) << e.what();
  }
  EXPECT_THROW(MotionSet::Load(test::DataPath("bvh/none"), std::nullopt), InputError);
}

TEST(MotionSet, LoadRefusesAClipWithNoFramesNamingIt) {
  const std::string dir = ::testing::TempDir() + "/motion_set_no_frames";
  std::filesystem::create_directories(dir);
  std::filesystem::copy_file(test::ShippedDataPath("clips/walk_normal.bvh"), dir + "/a.bvh",
                             std::filesystem::copy_options::overwrite_existing);
  const std::string text = ReadFileText(dir + "/a.bvh");
  std::ofstream(dir + "/b.bvh") << text.substr(0, text.find("Frames:"))
                                << "Frames: 0\nFrame Time: 0.0333333\n";
  try {
    MotionSet::Load(dir, std::nullopt);
    FAIL() << "accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(dir + "/b.bvh:"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("no frames"), std::string::npos) << e.what();
  }
}

// Files that write a position channel on every joint (the offset, on every frame) are the
// shared skeleton: they train alongside the usual layout's.
TEST(MotionSet, PositionChannelsThatRepeatTheOffsetsAreTheSameSkeleton) {
  const std::string dir = ::testing::TempDir() + "/motion_set_original";
  std::filesystem::create_directories(dir);
  std::filesystem::copy_file(test::DataPath("bvh/wave_left_original_20f.bvh"), dir + "/a.bvh",
                             std::filesystem::copy_options::overwrite_existing);
  std::filesystem::copy_file(test::DataPath("bvh/bow_active_30f.bvh"), dir + "/b.bvh",
                             std::filesystem::copy_options::overwrite_existing);
  const MotionSet set = MotionSet::Load(dir, std::nullopt);
  ASSERT_EQ(set.clips().size(), 2u);
  EXPECT_EQ(set.skeleton().num_channels(), 72);
  EXPECT_EQ(set.layout().num_angles(), 63);
  EXPECT_EQ(set.total_frames(), 20 + 30);
}

TEST(MotionSet, LoadReadsAFolderSpreadOverItsFiles) {
  const std::string dir = ::testing::TempDir() + "/motion_set";
  std::filesystem::create_directories(dir);
  for (const char* f : {"clips/walk_normal.bvh", "clips/wave_both_hands.bvh"}) {
    std::filesystem::copy_file(test::ShippedDataPath(f),
                               dir + "/" + std::filesystem::path(f).filename().string(),
                               std::filesystem::copy_options::overwrite_existing);
  }
  const MotionSet set = MotionSet::Load(dir, std::nullopt, 0, 2);
  ASSERT_EQ(set.clips().size(), 2u);
  EXPECT_EQ(set.clips()[0].name, "walk_normal.bvh");
  EXPECT_EQ(set.total_frames(), 195 + 176);
  EXPECT_EQ(set.layout().num_angles(), 63);
  EXPECT_EQ(set.clips()[1].angles.size(), 176u * 63);
  EXPECT_EQ(MotionSet::Load(dir, std::nullopt, 1).clips().size(), 1u);
}

TEST(WindowSampler, CleanWindowsComeFromTheClipsAndNoisyOnesDiffer) {
  const MotionSet set =
      MotionSet::FromBvh({{"walk", test::WalkClip()}, {"wave", test::WaveClip()}});
  WindowConfig config;
  config.startup_prob = config.gap_prob = 0.0;
  const WindowSampler sampler(set, config);
  EXPECT_EQ(sampler.num_windows(), (195 - 15) + (176 - 15));
  const int na = set.layout().num_angles();
  std::vector<double> clean(16 * na), noisy(16 * na);
  Rng rng(2);
  for (int i = 0; i < 20; ++i) {
    sampler.Sample(rng, clean.data(), noisy.data(), nullptr);
    // The clean window is 16 consecutive frames of one clip.
    bool found = false;
    for (const Clip& c : set.clips()) {
      for (int s = 0; s + 16 <= c.motion.num_frames && !found; ++s) {
        found = std::equal(clean.begin(), clean.end(), c.angles.begin() + s * na);
      }
    }
    EXPECT_TRUE(found);
    EXPECT_NE(clean, noisy);
  }
}

TEST(WindowSampler, PairedClipsTakeTheirNoisyInputFromThePipelinesOutput) {
  // The "pipeline output" here: the wave clip's own motion with every angle 2 degrees off.
  const std::string dir = ::testing::TempDir() + "/pipeline_pairs";
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  Bvh measured = test::WaveClip();
  for (double& v : measured.motion.values) v += 2.0;
  WriteBvh(dir + "/wave", measured.skeleton, measured.motion);
  MotionSet set = MotionSet::FromBvh({{"walk", test::WalkClip()}, {"wave", test::WaveClip()}});
  EXPECT_EQ(set.AttachPipelineOutputs(dir), 1);
  ASSERT_EQ(set.clips()[1].pipeline_angles.size(), 1u);
  EXPECT_TRUE(set.clips()[0].pipeline_angles.empty());

  WindowConfig config;
  config.startup_prob = config.gap_prob = 0.0;
  config.pipeline_prob = 1.0;
  const WindowSampler sampler(set, config);
  const int na = set.layout().num_angles();
  std::vector<double> clean(16 * na), noisy(16 * na), root(16 * 3);
  Rng rng(3);
  int paired = 0;
  for (int i = 0; i < 40; ++i) {
    sampler.Sample(rng, clean.data(), noisy.data(), nullptr, root.data());
    const std::vector<double>& wave = set.clips()[1].angles;
    bool from_wave = false;
    for (int s = 0; s + 16 <= 176 && !from_wave; ++s)
      from_wave = std::equal(clean.begin(), clean.end(), wave.begin() + s * na);
    if (!from_wave) {  // the walk: synthetic noise, which leaves the root where it is
      for (double r : root) ASSERT_EQ(r, 0.0);
      continue;
    }
    ++paired;
    for (size_t j = 0; j < clean.size(); ++j) ASSERT_NEAR(noisy[j] - clean[j], 2.0, 1e-4);
    // The twin's root moved with its channels.
    EXPECT_GT(std::abs(root[0]) + std::abs(root[1]) + std::abs(root[2]), 0.5);
  }
  EXPECT_GT(paired, 5);

  // A twin with another frame count is refused, naming the file.
  Bvh cut = test::WaveClip();
  cut.motion.num_frames -= 1;
  cut.motion.values.resize(static_cast<size_t>(cut.motion.num_frames) * cut.motion.num_channels);
  WriteBvh(dir + "/wave", cut.skeleton, cut.motion);
  try {
    set.AttachPipelineOutputs(dir);
    FAIL() << "expected an InputError";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("frames"), std::string::npos) << e.what();
  }
}

// The root offset of a twin is where it puts the top feature joint minus where the clip has
// it, in the frame of that joint's parent: a twin whose hips sit 3 units along the parent's x.
TEST(WindowSampler, ATwinsRootOffsetIsInTheParentsFrame) {
  const std::string dir = ::testing::TempDir() + "/root_twins";
  std::filesystem::create_directories(dir);
  Bvh measured = test::WaveClip();
  const int hips = measured.skeleton.Find("Hips");
  ASSERT_GE(hips, 0);
  const int x = measured.skeleton.channels(hips).position[0];
  ASSERT_GE(x, 0);
  for (int t = 0; t < measured.motion.num_frames; ++t) measured.motion.frame(t)[x] += 3.0;
  WriteBvh(dir + "/wave", measured.skeleton, measured.motion);
  MotionSet set = MotionSet::FromBvh({{"wave", test::WaveClip()}});
  ASSERT_EQ(set.AttachPipelineOutputs(dir), 1);
  WindowConfig config;
  config.startup_prob = config.gap_prob = 0.0;
  config.pipeline_prob = 1.0;
  const WindowSampler sampler(set, config);
  const int na = set.layout().num_angles();
  std::vector<double> clean(16 * na), noisy(16 * na), root(16 * 3);
  Rng rng(4);
  sampler.Sample(rng, clean.data(), noisy.data(), nullptr, root.data());
  EXPECT_EQ(clean, noisy);  // the angles are the clip's
  for (int t = 0; t < 16; ++t) {
    EXPECT_NEAR(root[t * 3], 3.0, 1e-6);
    EXPECT_NEAR(root[t * 3 + 1], 0.0, 1e-6);
    EXPECT_NEAR(root[t * 3 + 2], 0.0, 1e-6);
  }
}

// Joint `j`'s rotation in row `t` of a frames x num_angles array.
Eigen::Quaterniond RotationAt(const ChannelLayout& layout, const double* angles, int t, int j) {
  const double* a = angles + static_cast<size_t>(t) * layout.num_angles() + 3 * j;
  return QuatFromEuler(Eigen::Vector3d(a[0], a[1], a[2]), layout.orders[j]);
}

// The clip frame where window row 0 sits at `speed`: the origin o whose rows o + speed * t, for
// every t that lands on a whole frame, are the window's rows exactly; -1 when none is.
int WindowOrigin(const std::vector<double>& window, const Clip& clip, int na, double speed) {
  for (int o = 0; o + 15 * speed <= clip.motion.num_frames - 1; ++o) {
    bool all = true;
    for (int t = 0; t < 16 && all; ++t) {
      const double pos = o + t * speed;
      if (pos != std::floor(pos)) continue;
      all = std::equal(window.begin() + t * na, window.begin() + (t + 1) * na,
                       clip.angles.begin() + static_cast<size_t>(pos) * na);
    }
    if (all) return o;
  }
  return -1;
}

// Speed augmentation: a window at speed 1.5 is the clip's frames 1.5 apart, each joint's rotation
// slerped between the two clip frames around it and written on the clip's own Euler branch; one
// the clip is too short for plays at 1.
TEST(WindowSampler, ASpeedPlaysTheClipFasterWithItsRotationsSlerped) {
  const MotionSet set = MotionSet::FromBvh({{"walk", test::WalkClip()}});
  const ChannelLayout& layout = set.layout();
  const Clip& clip = set.clips()[0];
  const int na = layout.num_angles();
  WindowConfig config;
  config.startup_prob = config.gap_prob = 0.0;
  config.noise = *NoiseConfig::FromPreset("none");
  config.speed_min = config.speed_max = 1.5;
  std::vector<double> clean(16 * na), noisy(16 * na);
  Rng rng(5);
  for (int i = 0; i < 5; ++i) {
    WindowSampler(set, config).Sample(rng, clean.data(), noisy.data(), nullptr);
    EXPECT_EQ(clean, noisy);  // no noise
    const int o = WindowOrigin(clean, clip, na, 1.5);
    ASSERT_GE(o, 0) << "the even rows are not clip frames 3 apart";
    for (int t = 1; t < 16; t += 2) {  // halfway between clip frames o + 1.5 t -/+ 0.5
      const int before = o + (3 * t - 1) / 2;
      for (int j = 0; j < layout.num_joints(); ++j) {
        const Eigen::Quaterniond want =
            RotationAt(layout, clip.angles.data(), before, j)
                .slerp(0.5, RotationAt(layout, clip.angles.data(), before + 1, j));
        EXPECT_LT(GeodesicDistanceDeg(RotationAt(layout, clean.data(), t, j), want), 1e-6);
        for (int k = 0; k < 3; ++k) {  // between the clip's channels (the short way round)
          const size_t a = static_cast<size_t>(before) * na + 3 * j + k;
          const double value = clean[t * na + 3 * j + k];
          EXPECT_LT(std::abs(WrapDeg(value - clip.angles[a])) +
                        std::abs(WrapDeg(value - clip.angles[a + na])),
                    std::abs(WrapDeg(clip.angles[a + na] - clip.angles[a])) + 5.0);
        }
      }
    }
  }
  // Faster than the clip allows (15 x 20 frames for a 195-frame clip): consecutive frames.
  config.speed_min = config.speed_max = 20.0;
  WindowSampler(set, config).Sample(rng, clean.data(), noisy.data(), nullptr);
  EXPECT_GE(WindowOrigin(clean, clip, na, 1.0), 0);
}

// A twin's error goes with the window at its own size: a twin turned 3 degrees about x on even
// frames and 6 on odd ones gives every resampled frame an error of 3 or 6 degrees, never a
// blend of the two, about the resampled clean frame.
TEST(WindowSampler, ASpeedCarriesATwinsErrorFromTheNearestFrameUnsmoothed) {
  const std::string dir = ::testing::TempDir() + "/speed_twins";
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  const Bvh& walk = test::WalkClip();
  const ChannelLayout layout = ChannelLayout::FromSkeleton(walk.skeleton);
  const int na = layout.num_angles();
  Bvh twin = walk;
  std::vector<double> angles(na);
  for (int t = 0; t < twin.motion.num_frames; ++t) {
    layout.AnglesFromFrame(twin.motion.frame(t), angles.data());
    const Eigen::Quaterniond turn(
        Eigen::AngleAxisd((t % 2 ? 6.0 : 3.0) * M_PI / 180.0, Eigen::Vector3d::UnitX()));
    for (int j = 0; j < layout.num_joints(); ++j) {
      const Eigen::Vector3d e =
          EulerFromQuatNear(turn * RotationAt(layout, angles.data(), 0, j), layout.orders[j],
                            Eigen::Vector3d(angles[3 * j], angles[3 * j + 1], angles[3 * j + 2]));
      for (int k = 0; k < 3; ++k) angles[3 * j + k] = e[k];
    }
    layout.AnglesToFrame(angles.data(), twin.motion.frame(t));
  }
  WriteBvh(dir + "/walk", twin.skeleton, twin.motion);
  MotionSet set = MotionSet::FromBvh({{"walk", walk}});
  ASSERT_EQ(set.AttachPipelineOutputs(dir), 1);
  WindowConfig config;
  config.startup_prob = config.gap_prob = 0.0;
  config.pipeline_prob = 1.0;
  config.speed_min = 0.8;
  config.speed_max = 1.25;
  const WindowSampler sampler(set, config);
  std::vector<double> clean(16 * na), noisy(16 * na);
  Rng rng(6);
  int threes = 0, sixes = 0;
  for (int i = 0; i < 10; ++i) {
    sampler.Sample(rng, clean.data(), noisy.data(), nullptr);
    for (int t = 0; t < 16; ++t) {
      for (int j = 0; j < layout.num_joints(); ++j) {
        const Eigen::Quaterniond error = RotationAt(layout, noisy.data(), t, j) *
                                         RotationAt(layout, clean.data(), t, j).inverse();
        const Eigen::AngleAxisd turn(error);
        const double deg = turn.angle() * 180.0 / M_PI;
        ASSERT_TRUE(std::abs(deg - 3.0) < 2e-3 || std::abs(deg - 6.0) < 2e-3) << deg;
        EXPECT_GT(std::abs(turn.axis().x()), 1.0 - 1e-4);
        (deg < 4.5 ? threes : sixes) += j == 0;
      }
    }
  }
  EXPECT_GT(threes, 30);
  EXPECT_GT(sixes, 30);
  // The window was resampled: some window's rows are not consecutive clip frames.
  bool stretched = false;
  for (int i = 0; i < 10 && !stretched; ++i) {
    sampler.Sample(rng, clean.data(), noisy.data(), nullptr);
    stretched = WindowOrigin(clean, set.clips()[0], na, 1.0) < 0;
  }
  EXPECT_TRUE(stretched);
}

TEST(WindowSampler, StartupWindowsRepeatTheirFirstFrame) {
  const MotionSet set = MotionSet::FromBvh({{"walk", test::WalkClip()}});
  WindowConfig config;
  config.startup_prob = 1.0;
  config.gap_prob = 0.0;
  config.noise = *NoiseConfig::FromPreset("none");
  const WindowSampler sampler(set, config);
  const int na = set.layout().num_angles();
  std::vector<double> clean(16 * na), noisy(16 * na);
  Rng rng(9);
  sampler.Sample(rng, clean.data(), noisy.data(), nullptr);
  EXPECT_EQ(clean, noisy);
  EXPECT_TRUE(
      std::equal(clean.begin(), clean.begin() + na, clean.begin() + na));  // frames 0 and 1 equal
}

}  // namespace
}  // namespace mocap
