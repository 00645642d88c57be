#include "ik/bvh.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <regex>

#include "ik/fk.h"
#include "ik/input_error.h"
#include "tests/ik/test_paths.h"

namespace mocap {
namespace {

using test::DataPath;

TEST(ReadBvh, TinyFileLayout) {
  const Bvh bvh = ReadBvh(DataPath("bvh/tiny.bvh"));
  const Skeleton& s = bvh.skeleton;
  ASSERT_EQ(s.num_joints(), 5);  // Hips, Chest, Chest_End, Leg, Leg_End
  EXPECT_EQ(s.name(0), "Hips");
  EXPECT_EQ(s.name(2), "Chest_End");
  EXPECT_TRUE(s.is_end_site(2));
  EXPECT_EQ(s.parent(3), 0);
  EXPECT_EQ(s.num_channels(), 12);
  EXPECT_EQ(s.channels(3).rotation_order, EulerOrder::kXYZ);
  EXPECT_EQ(s.channels(1).rotation_order, EulerOrder::kZXY);
  EXPECT_EQ(s.channels(3).first, 9);
  EXPECT_EQ(bvh.motion.num_frames, 2);
  EXPECT_NEAR(bvh.motion.frame_time_s, 0.0333333, 1e-12);
  EXPECT_DOUBLE_EQ(bvh.motion.frame(1)[11], -90);
  EXPECT_EQ(s.offset(4), Eigen::Vector3d(0, -8, 0));
}

TEST(ReadBvh, CrlfTabsAndTrailingBlanksReadTheSame) {
  const Bvh plain = ReadBvh(DataPath("bvh/tiny.bvh"));
  const Bvh crlf = ReadBvh(DataPath("bvh/tiny_crlf_blanks.bvh"));
  EXPECT_EQ(plain.motion.values, crlf.motion.values);
  EXPECT_EQ(plain.skeleton.num_joints(), crlf.skeleton.num_joints());
  EXPECT_EQ(crlf.skeleton.name(1), "Chest");
}

TEST(ReadBvh, SharedDatasetLayouts) {
  // Paper layout: joint_Root and Hips with 6 channels, 3 on every other joint.
  const Bvh paper = ReadBvh(DataPath("bvh/bow_active_30f.bvh"));
  EXPECT_EQ(paper.skeleton.Joints().size(), 22u);
  EXPECT_EQ(paper.skeleton.num_channels(), 6 + 6 + 20 * 3);
  EXPECT_EQ(paper.motion.num_frames, 30);
  // As distributed: 6 channels on every joint.
  const Bvh original = ReadBvh(DataPath("bvh/wave_left_original_20f.bvh"));
  EXPECT_EQ(original.skeleton.num_channels(), 22 * 6);
}

// Every hand-written malformed file names itself and the expected line: NAME@LINE.bvh.
TEST(ReadBvh, MalformedFilesNameFileAndLine) {
  int checked = 0;
  for (const auto& entry : std::filesystem::directory_iterator(DataPath("bvh/malformed"))) {
    const std::string path = entry.path().string();
    const std::string stem = entry.path().stem().string();
    const int line = std::stoi(stem.substr(stem.find('@') + 1));
    try {
      ReadBvh(path);
      ADD_FAILURE() << path << " was accepted";
    } catch (const InputError& e) {
      EXPECT_EQ(e.line(), line) << e.what();
      EXPECT_EQ(std::string(e.what()).rfind(path + ":" + std::to_string(line) + ": ", 0), 0u) << e.what();
    }
    ++checked;
  }
  EXPECT_GE(checked, 12);
}

TEST(ReadBvh, SpecificMessages) {
  auto message = [](const std::string& name) {
    try {
      ReadBvh(DataPath("bvh/malformed/" + name));
    } catch (const InputError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  EXPECT_NE(message("unknown_keyword@6.bvh").find("unknown keyword 'JIONT'"), std::string::npos);
  EXPECT_NE(message("short_frame_line@29.bvh").find("has 11 values, expected 12"), std::string::npos);
  EXPECT_NE(message("truncated_frames@28.bvh").find("after 1 of 2 frames"), std::string::npos);
  EXPECT_NE(message("non_finite@29.bvh").find("not a finite number"), std::string::npos);
  EXPECT_NE(message("unbalanced_braces@24.bvh").find("unbalanced braces"), std::string::npos);
}

TEST(ReadBvh, MissingFileIsAnInputError) {
  EXPECT_THROW(ReadBvh(DataPath("bvh/no_such_file.bvh")), InputError);
}

TEST(ReadBvh, ExtraFrameLinesAreAnError) {
  std::string text = ReadFileText(DataPath("bvh/tiny.bvh"));
  text += "1 2 3 0 0 0 0 0 0 0 0 0\n";
  EXPECT_THROW(ParseBvh(text, "extra.bvh"), InputError);
}

// tiny.bvh's hierarchy (lines 1-25) with another motion header.
std::string TinyWithFrames(const std::string& frames) {
  const std::string base = ReadFileText(DataPath("bvh/tiny.bvh"));
  return base.substr(0, base.find("Frames:")) + "Frames: " + frames + "\nFrame Time: 0.0333333\n";
}

TEST(ReadBvh, AFrameCountBeyondWhatTheFileHoldsIsAnInputError) {
  // 99,999,999 frames of 12 values declared, none there: an error naming the file and the
  // last line, not the ~9.6 GB the header asks for (std::bad_alloc).
  try {
    ParseBvh(TinyWithFrames("99999999"), "huge.bvh");
    FAIL() << "accepted";
  } catch (const InputError& e) {
    EXPECT_EQ(e.source(), "huge.bvh");
    EXPECT_EQ(e.line(), 27);
    EXPECT_NE(std::string(e.what()).find("file ends after 0 of 99999999 frames"), std::string::npos)
        << e.what();
  }
  // Frames that are there still read, whatever the count says beyond them.
  try {
    ParseBvh(TinyWithFrames("99999999") + "1 2 3 0 0 0 0 0 0 0 0 0\n", "huge.bvh");
    FAIL() << "accepted";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("file ends after 1 of 99999999 frames"), std::string::npos)
        << e.what();
  }
}

TEST(ReadBvhClip, AClipWithNoFramesIsRefusedNamingFileAndLine) {
  const std::string text = TinyWithFrames("0");
  EXPECT_EQ(ParseBvh(text, "skeleton.bvh").motion.num_frames, 0);  // a skeleton: fine
  try {
    ParseBvhClip(text, "empty.bvh");
    FAIL() << "accepted";
  } catch (const InputError& e) {
    EXPECT_EQ(e.source(), "empty.bvh");
    EXPECT_EQ(e.line(), 26);
    EXPECT_NE(std::string(e.what()).find("no frames"), std::string::npos) << e.what();
  }
  const std::string path = testing::TempDir() + "/no_frames.bvh";
  { std::ofstream(path) << text; }
  try {
    ReadBvhClip(path);
    FAIL() << "accepted";
  } catch (const InputError& e) {
    EXPECT_EQ(e.source(), path);
  }
  EXPECT_EQ(ReadBvhClip(DataPath("bvh/tiny.bvh")).motion.num_frames, 2);
}

TEST(ReadBvh, GarbageNeverCrashes) {
  const std::string base = ReadFileText(DataPath("bvh/tiny.bvh"));
  // Every prefix of a valid file is either rejected with an InputError or (only the whole
  // file) accepted: never a crash or a silent partial read.
  for (size_t n = 0; n < base.size(); ++n) {
    const std::string prefix = base.substr(0, n);
    try {
      const Bvh bvh = ParseBvh(prefix, "prefix.bvh");
      // Only prefixes that keep every value line whole (up to the final number) may parse.
      EXPECT_GE(n, base.size() - 2);  // or the last number cut to a shorter valid one
      EXPECT_EQ(bvh.motion.num_frames, 2);
    } catch (const InputError&) {
    }
  }
}

void ExpectSameMotion(const Bvh& a, const Bvh& b, double tol) {
  ASSERT_EQ(a.skeleton.num_joints(), b.skeleton.num_joints());
  for (int j = 0; j < a.skeleton.num_joints(); ++j) {
    EXPECT_EQ(a.skeleton.name(j), b.skeleton.name(j));
    EXPECT_EQ(a.skeleton.parent(j), b.skeleton.parent(j));
    EXPECT_TRUE(a.skeleton.offset(j).isApprox(b.skeleton.offset(j), 1e-9) ||
                (a.skeleton.offset(j) - b.skeleton.offset(j)).norm() < 1e-5);
    EXPECT_EQ(a.skeleton.channel_types(j), b.skeleton.channel_types(j));
  }
  ASSERT_EQ(a.motion.values.size(), b.motion.values.size());
  for (size_t i = 0; i < a.motion.values.size(); ++i) {
    ASSERT_NEAR(a.motion.values[i], b.motion.values[i], tol) << i;
  }
  EXPECT_NEAR(a.motion.frame_time_s, b.motion.frame_time_s, 1e-7);
}

TEST(WriteBvh, RoundTripWithinTolerance) {
  for (const char* name : {"bvh/tiny.bvh", "bvh/bow_active_30f.bvh", "bvh/wave_left_original_20f.bvh"}) {
    const Bvh first = ReadBvh(DataPath(name));
    const Bvh second = ParseBvh(FormatBvh(first.skeleton, first.motion), "written");
    ExpectSameMotion(first, second, 1e-5);
  }
}

TEST(WriteBvh, ComputedValuesRoundTripWithinTolerance) {
  Bvh bvh = ReadBvh(DataPath("bvh/tiny.bvh"));
  for (double& v : bvh.motion.values) v = v * 1.234567891 + 0.000123456789;
  bvh.motion.values[0] = 1e-7;  // tiny values survive as 0 within tolerance
  const Bvh back = ParseBvh(FormatBvh(bvh.skeleton, bvh.motion), "written");
  ExpectSameMotion(bvh, back, 1e-6);
}

TEST(WriteBvh, OutputLooksLikeWhatBlenderReads) {
  const Bvh bvh = ReadBvh(DataPath("bvh/tiny.bvh"));
  const std::string text = FormatBvh(bvh.skeleton, bvh.motion);
  EXPECT_EQ(text.rfind("HIERARCHY\nROOT Hips\n{\n\tOFFSET 0 0 0\n\tCHANNELS 6 Xposition", 0), 0u);
  EXPECT_NE(text.find("\t\tEnd Site\n\t\t{\n\t\t\tOFFSET 0 5 0\n\t\t}\n"), std::string::npos);
  EXPECT_NE(text.find("MOTION\nFrames: 2\nFrame Time: 0.0333333\n"), std::string::npos);
  // No exponents, no "-0", nothing Blender's float() would choke on.
  EXPECT_FALSE(std::regex_search(text, std::regex("[0-9]e[-+]")));
  EXPECT_FALSE(std::regex_search(text, std::regex("(^| )-0( |$)")));
}

TEST(RotationsOnly, DropsConstantPositionChannelsLosslessly) {
  const Bvh original = ReadBvh(DataPath("bvh/wave_left_original_20f.bvh"));
  const Bvh paper = RotationsOnly(original);
  const Skeleton& s = paper.skeleton;
  EXPECT_EQ(s.num_channels(), 6 + 6 + 20 * 3);
  EXPECT_TRUE(s.channels(s.Find("Hips")).has_position());  // Hips moves: kept
  EXPECT_FALSE(s.channels(s.Find("Spine")).has_position());
  // World positions of every joint are unchanged.
  WorldPose a, b;
  for (int f = 0; f < original.motion.num_frames; ++f) {
    ForwardKinematics(original.skeleton, original.motion.frame(f), &a);
    ForwardKinematics(s, paper.motion.frame(f), &b);
    for (int j = 0; j < s.num_joints(); ++j) EXPECT_LT((a.position[j] - b.position[j]).norm(), 1e-9);
  }
}

TEST(WithoutOffsetPositions, PositionsOnEveryJointHoldingTheOffsetAreTheSameSkeleton) {
  const Bvh original = ReadBvh(DataPath("bvh/wave_left_original_20f.bvh"));
  ASSERT_EQ(original.skeleton.num_channels(), 22 * 6);
  const Bvh bound = ReadBvhClip(DataPath("bvh/wave_left_original_20f.bvh"));
  const Bvh paper = RotationsOnly(original);
  ASSERT_EQ(bound.skeleton.num_channels(), 6 + 6 + 20 * 3);
  for (int j = 0; j < paper.skeleton.num_joints(); ++j) {
    EXPECT_EQ(bound.skeleton.channel_types(j), paper.skeleton.channel_types(j));
    EXPECT_EQ(bound.skeleton.offset(j), original.skeleton.offset(j));  // offsets kept
  }
  WorldPose a, b;
  for (int f = 0; f < original.motion.num_frames; ++f) {
    ForwardKinematics(original.skeleton, original.motion.frame(f), &a);
    ForwardKinematics(bound.skeleton, bound.motion.frame(f), &b);
    for (int j = 0; j < original.skeleton.num_joints(); ++j)
      EXPECT_LT((a.position[j] - b.position[j]).norm(), 1e-3);
  }
  // A file in the usual layout is left alone, even where RotationsOnly would change it.
  Bvh still = ReadBvh(DataPath("bvh/bow_active_30f.bvh"));
  const JointChannels& hips = still.skeleton.channels(still.skeleton.Find("Hips"));
  ASSERT_TRUE(hips.has_position());
  for (int f = 0; f < still.motion.num_frames; ++f)
    for (int axis = 0; axis < 3; ++axis) still.motion.frame(f)[hips.position[axis]] = 1.0;
  EXPECT_EQ(WithoutOffsetPositions(still).skeleton.num_channels(), still.skeleton.num_channels());
  EXPECT_LT(RotationsOnly(still).skeleton.num_channels(), still.skeleton.num_channels());
  // A position that is constant but not the offset is motion: kept.
  Bvh moved = original;
  const JointChannels& spine = moved.skeleton.channels(moved.skeleton.Find("Spine"));
  for (int f = 0; f < moved.motion.num_frames; ++f) moved.motion.frame(f)[spine.position[1]] += 2.0;
  EXPECT_EQ(WithoutOffsetPositions(moved).skeleton.num_channels(), 6 + 6 + 20 * 3 + 3);
}

}  // namespace
}  // namespace mocap
