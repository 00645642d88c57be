#include "capture/openpose_json.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "ik/input_error.h"
#include "tests/capture/test_util.h"

namespace mocap {
namespace {

// Two people in BODY_25, as OpenPose writes them (undetected keypoints 0,0,0).
std::string TwoPeopleBody25() {
  std::string a, b;
  for (int k = 0; k < 25; ++k) {
    a += (k ? "," : "") +
         (k == 3 ? std::string("0,0,0")
                 : std::to_string(600 + k) + ".5," + std::to_string(500 + 3 * k) + ",0.75");
    b += (k ? "," : "") + std::to_string(80 + k) + "," + std::to_string(300 + k) + ",0.4";
  }
  return "{\"version\":1.3,\"people\":[{\"person_id\":[-1],\"pose_keypoints_2d\":[" + a +
         "],\"face_keypoints_2d\":[],\"hand_left_keypoints_2d\":[],\"hand_right_keypoints_2d\":[],"
         "\"pose_keypoints_3d\":[],\"face_keypoints_3d\":[],\"hand_left_keypoints_3d\":[],"
         "\"hand_right_keypoints_3d\":[]},{\"person_id\":[3],\"pose_keypoints_2d\":[" +
         b + "]}]}";
}

TEST(OpenPoseJson, ParsesPeopleAndMissingKeypoints) {
  CameraFrame2D f;
  ParseOpenPoseJson(TwoPeopleBody25(), "cam01_000000000007_keypoints.json", Body25(), &f);
  ASSERT_EQ(f.num_people, 2);
  EXPECT_EQ(f.layout, &Body25());
  EXPECT_FLOAT_EQ(f.person(0)[0].x, 600.5f);
  EXPECT_FLOAT_EQ(f.person(0)[0].y, 500.0f);
  EXPECT_FLOAT_EQ(f.person(0)[0].confidence, 0.75f);
  EXPECT_FALSE(f.person(0)[3].detected());  // 0,0,0 is missing, not a point at the origin
  EXPECT_FLOAT_EQ(f.person(1)[24].x, 104.0f);
  EXPECT_EQ(f.track_ids[0], 0);
  EXPECT_EQ(f.track_ids[1], 3);
}

TEST(OpenPoseJson, NoPeopleIsAnEmptyFrame) {
  CameraFrame2D f;
  ParseOpenPoseJson("{\"version\":1.3,\"people\":[]}", "x.json", Halpe26(), &f);
  EXPECT_EQ(f.num_people, 0);
}

TEST(OpenPoseJson, ErrorsNameTheFileAndField) {
  CameraFrame2D f;
  try {
    ParseOpenPoseJson(TwoPeopleBody25(), "x.json", Halpe26(), &f);
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find(
                  "x.json: people[0].pose_keypoints_2d: expected 78 numbers (HALPE_26), got 75"),
              std::string::npos)
        << e.what();
  }
  EXPECT_THROW(ParseOpenPoseJson("{\"people\": [", "x.json", Body25(), &f), InputError);
  EXPECT_THROW(ParseOpenPoseJson("{\"version\": 1.3}", "x.json", Body25(), &f), InputError);
  std::string bad = TwoPeopleBody25();
  bad.replace(bad.find("0.75"), 4, "\"a\"");
  EXPECT_THROW(ParseOpenPoseJson(bad, "x.json", Body25(), &f), InputError);
  // Found by fuzzing: numbers too large for a double, or for a float.
  for (const char* number : {"0.9e1828", "1e300"}) {
    bad = TwoPeopleBody25();
    bad.replace(bad.find("0.75"), 4, number);
    EXPECT_THROW(ParseOpenPoseJson(bad, "x.json", Body25(), &f), InputError) << number;
  }
}

TEST(OpenPoseJson, FormatParseRoundTrip) {
  CameraFrame2D f;
  ParseOpenPoseJson(TwoPeopleBody25(), "in.json", Body25(), &f);
  CameraFrame2D g;
  ParseOpenPoseJson(FormatOpenPoseJson(f), "out.json", Body25(), &g);
  ASSERT_EQ(g.num_people, 2);
  for (size_t i = 0; i < f.keypoints.size(); ++i) {
    EXPECT_NEAR(g.keypoints[i].x, f.keypoints[i].x, 1e-3);
    EXPECT_NEAR(g.keypoints[i].y, f.keypoints[i].y, 1e-3);
    EXPECT_NEAR(g.keypoints[i].confidence, f.keypoints[i].confidence, 1e-5);
  }
  EXPECT_EQ(g.track_ids, f.track_ids);
}

TEST(OpenPoseJson, FrameNumberFromFileName) {
  EXPECT_EQ(FrameNumberFromFileName("cam01_000000000042_keypoints.json"), 42);
  EXPECT_EQ(FrameNumberFromFileName("video_2_000000000042_keypoints.json"), 42);
  EXPECT_EQ(FrameNumberFromFileName("cam01.0042.json"), 42);
  EXPECT_EQ(FrameNumberFromFileName("Static_cam_01.00001.json"), 1);
  EXPECT_EQ(FrameNumberFromFileName("keypoints.json"), -1);
  EXPECT_EQ(OpenPoseFileName("cam_01", 42), "cam_01_000000000042_keypoints.json");
  EXPECT_EQ(FrameNumberFromFileName(OpenPoseFileName("cam_01", 42)), 42);
}

class OpenPoseFoldersTest : public ::testing::Test {
 protected:
  void Write(const std::string& folder, const std::string& file) {
    std::filesystem::create_directories(dir_.path() / folder);
    CameraFrame2D f;
    f.Resize(&Halpe26(), 1);
    for (int k = 0; k < 26; ++k) f.person(0)[k] = Keypoint2D{10.0f * k, 20.0f, 0.9f};
    f.track_ids[0] = 1;
    WriteOpenPoseJson((dir_.path() / folder / file).string(), f);
  }
  test::TempDir dir_{"openpose"};
  Rig rig_ = test::TestRing(2);  // cam_01, cam_02
};

TEST_F(OpenPoseFoldersTest, MatchesFoldersToCamerasByName) {
  Write("cam02_json", "cam02_000000000005_keypoints.json");
  Write("cam02_json", "cam02_000000000006_keypoints.json");
  Write("cam01_json", "cam01_000000000006_keypoints.json");
  Write("cam01_json", "cam01_000000000007_keypoints.json");
  std::filesystem::create_directories(dir_.path() / "videos");
  const OpenPoseFolders folders(dir_.path().string(), rig_, Halpe26());
  EXPECT_TRUE(folders.matched_by_name());
  EXPECT_EQ(std::filesystem::path(folders.folder(0)).filename(), "cam01_json");
  EXPECT_EQ(folders.frame_numbers(), (std::vector<int64_t>{5, 6, 7}));
  EXPECT_FALSE(folders.Has(0, 5));
  EXPECT_TRUE(folders.Has(1, 5));
  CameraFrame2D f;
  EXPECT_FALSE(folders.Read(0, 5, &f));
  ASSERT_TRUE(folders.Read(1, 6, &f));
  EXPECT_EQ(f.camera, 1);
  EXPECT_EQ(f.frame_number, 6);
  EXPECT_FLOAT_EQ(f.person(0)[2].x, 20.0f);
}

TEST_F(OpenPoseFoldersTest, FallsBackToSortedOrderWhenNamesDiffer) {
  Write("side_json", "side.0001.json");
  Write("front_json", "front.0001.json");
  const OpenPoseFolders folders(dir_.path().string(), rig_, Halpe26());
  EXPECT_FALSE(folders.matched_by_name());
  EXPECT_EQ(std::filesystem::path(folders.folder(0)).filename(), "front_json");
  EXPECT_EQ(std::filesystem::path(folders.folder(1)).filename(), "side_json");
}

TEST_F(OpenPoseFoldersTest, RejectsWrongFolderCountsAndDuplicateFrames) {
  Write("front_json", "a_000000000001_keypoints.json");
  EXPECT_THROW(OpenPoseFolders(dir_.path().string(), rig_, Halpe26()), InputError);
  Write("cam_01_json", "a_000000000001_keypoints.json");
  Write("cam_02_json", "a_000000000001_keypoints.json");
  Write("cam_02_json", "b.0001.json");
  EXPECT_THROW(OpenPoseFolders(dir_.path().string(), rig_, Halpe26()), InputError);
  EXPECT_THROW(OpenPoseFolders(dir_.Path("nowhere"), rig_, Halpe26()), InputError);
}

}  // namespace
}  // namespace mocap
