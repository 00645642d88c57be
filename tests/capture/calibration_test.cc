#include "capture/calibration.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "ik/bvh.h"
#include "ik/input_error.h"
#include "tests/capture/test_util.h"
#include "tests/ik/test_paths.h"

namespace mocap {
namespace {

std::string Calib(const std::string& name) { return test::DataPath("calib/" + name); }

void ExpectSameCamera(const Camera& a, const Camera& b, double tolerance = 1e-12) {
  SCOPED_TRACE(a.name);
  EXPECT_EQ(a.name, b.name);
  EXPECT_EQ(a.width, b.width);
  EXPECT_EQ(a.height, b.height);
  EXPECT_NEAR(a.fx, b.fx, tolerance);
  EXPECT_NEAR(a.fy, b.fy, tolerance);
  EXPECT_NEAR(a.cx, b.cx, tolerance);
  EXPECT_NEAR(a.cy, b.cy, tolerance);
  for (int i = 0; i < 5; ++i) EXPECT_NEAR(a.distortion[i], b.distortion[i], tolerance);
  EXPECT_EQ(a.fisheye, b.fisheye);
  EXPECT_LT((a.Rotation() - b.Rotation()).norm(), 1e-9);
  EXPECT_LE((a.translation_m - b.translation_m).norm(), tolerance);
}

TEST(Calibration, ReadsPose2SimToml) {
  const Rig rig = ReadCalibration(Calib("pose2sim_calib.toml"));
  ASSERT_EQ(rig.size(), 4);
  EXPECT_EQ(rig.Names(), (std::vector<std::string>{"cam_01", "cam_02", "cam_03", "cam_04"}));
  const Camera& c = rig.cameras[2];  // the file's literals
  EXPECT_EQ(c.width, 1920);
  EXPECT_EQ(c.height, 1080);
  EXPECT_DOUBLE_EQ(c.fx, 1128.75);
  EXPECT_DOUBLE_EQ(c.fy, 1130.25);
  EXPECT_DOUBLE_EQ(c.cx, 955.0);
  EXPECT_DOUBLE_EQ(c.cy, 544.5);
  EXPECT_EQ(c.num_distortion, 4);
  EXPECT_DOUBLE_EQ(c.distortion[0], -0.043);
  EXPECT_DOUBLE_EQ(c.distortion[3], 0.00027);
  EXPECT_DOUBLE_EQ(c.rotation_rodrigues.x(), 1.601863095254);
  EXPECT_DOUBLE_EQ(c.translation_m.z(), 4.145845794567);
  // Z up, cameras on a ring of about 3.6 m at about 1.7 m.
  for (const Camera& cam : rig.cameras) {
    const Eigen::Vector3d centre = cam.Centre();
    EXPECT_NEAR(std::hypot(centre.x(), centre.y()), 3.6, 0.3) << cam.name;
    EXPECT_NEAR(centre.z(), 1.7, 0.2) << cam.name;
  }
}

TEST(Calibration, ReadsEasyMocapIntriAndExtri) {
  const Rig pose2sim = ReadCalibration(Calib("pose2sim_calib.toml"));
  for (const char* file : {"easymocap/intri.yml", "easymocap/extri.yml"}) {
    const Rig rig = ReadCalibration(Calib(file));
    ASSERT_EQ(rig.size(), 4) << file;
    for (int c = 0; c < 4; ++c) {
      EXPECT_EQ(rig.cameras[c].num_distortion, 5);  // EasyMocap writes k3 (0 here)
      ExpectSameCamera(rig.cameras[c], pose2sim.cameras[c], 1e-12);
    }
  }
}

TEST(Calibration, EasyMocapRodriguesAndMatrixAgree) {
  // The fixture has both R_ (Rodrigues) and Rot_ (3x3); without R_ the matrix is used.
  test::TempDir dir("easymocap");
  std::ifstream in(Calib("easymocap/extri.yml"));
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  // Drop every R_ block (5 lines each).
  std::string out;
  std::istringstream lines(text);
  std::string line;
  int skip = 0;
  while (std::getline(lines, line)) {
    if (line.rfind("R_", 0) == 0) skip = 5;
    if (skip > 0) {
      --skip;
      continue;
    }
    out += line + "\n";
  }
  std::ofstream(dir.Path("extri.yml")) << out;
  std::filesystem::copy(Calib("easymocap/intri.yml"), dir.Path("intri.yml"));
  const Rig from_matrix = ReadCalibration(dir.Path("intri.yml"));
  const Rig from_rodrigues = ReadCalibration(Calib("easymocap/intri.yml"));
  for (int c = 0; c < 4; ++c) {
    EXPECT_LT((from_matrix.cameras[c].Rotation() - from_rodrigues.cameras[c].Rotation()).norm(),
              1e-9);
  }
}

TEST(Calibration, EasyMocapWithoutImageSizeEstimatesIt) {
  test::TempDir dir("easymocap_size");
  std::ofstream(dir.Path("calib.yml"))
      << "%YAML:1.0\n---\nnames:\n  - \"1\"\n"
         "K_1: !!opencv-matrix\n  rows: 3\n  cols: 3\n  dt: d\n"
         "  data: [1000.0, 0.0, 640.0, 0.0, 1000.0, 360.0, 0.0, 0.0, 1.0]\n"
         "dist_1: !!opencv-matrix\n  rows: 1\n  cols: 5\n  dt: d\n"
         "  data: [0.1, 0.0, 0.0, 0.0, 0.0]\n"
         "R_1: !!opencv-matrix\n  rows: 3\n  cols: 1\n  dt: d\n  data: [0.0, 0.0, 0.0]\n"
         "T_1: !!opencv-matrix\n  rows: 3\n  cols: 1\n  dt: d\n  data: [0.0, 0.0, 2.0]\n";
  const Rig rig = ReadCalibration(dir.Path("calib.yml"));
  ASSERT_EQ(rig.size(), 1);
  EXPECT_EQ(rig.cameras[0].name, "1");
  EXPECT_EQ(rig.cameras[0].width, 1280);
  EXPECT_EQ(rig.cameras[0].height, 720);
}

TEST(Calibration, ReadsOpenCvCalibrationSample) {
  const Rig rig = ReadCalibration(Calib("opencv_sample_cam_02.yml"));
  ASSERT_EQ(rig.size(), 1);
  Camera expected = ReadCalibration(Calib("pose2sim_calib.toml")).cameras[1];
  expected.name = "opencv_sample_cam_02";  // no camera_name: the file's stem
  expected.rotation_rodrigues.setZero();   // intrinsics only: the camera is the world origin
  expected.translation_m.setZero();
  ExpectSameCamera(rig.cameras[0], expected);
}

TEST(Calibration, ReadsAniposeInFileOrder) {
  CalibrationOptions mm;
  mm.file_unit_m = 0.001;
  const Rig rig = ReadCalibration(Calib("anipose_calibration.toml"), mm);
  ASSERT_EQ(rig.size(), 11);
  // Tables cam_0 .. cam_10 named A .. K: cam_10 (K) stays last, not after cam_1.
  for (int i = 0; i < 11; ++i)
    EXPECT_EQ(rig.cameras[i].name, std::string(1, static_cast<char>('A' + i)));
  EXPECT_DOUBLE_EQ(rig.cameras[10].fx, 1205.0);
  EXPECT_EQ(rig.cameras[10].num_distortion, 5);
  // Millimetres: camera centres about 4.2 m out and 1.9 m up (Y up).
  for (const Camera& c : rig.cameras) {
    const Eigen::Vector3d centre = c.Centre();
    EXPECT_NEAR(std::hypot(centre.x(), centre.z()), 4.2, 0.4) << c.name;
    EXPECT_NEAR(centre.y(), 1.9, 0.2) << c.name;
  }
  // cam_0's translation in the file: [ 0.0, 981.32080099, 4129.928780929] (mm).
  EXPECT_NEAR(rig.cameras[0].translation_m.y(), 0.98132080099, 1e-15);
  EXPECT_NEAR(rig.cameras[0].translation_m.z(), 4.129928780929, 1e-15);
}

TEST(Calibration, MalformedFilesNameTheCameraFieldAndLine) {
  const std::map<std::string, std::string> field = {
      {"missing_matrix", "camera 'cam_02': matrix: missing"},
      {"matrix_2x3", "camera 'cam_02': matrix: expected 3x3, got 2x3"},
      {"nan_focal", "camera 'cam_02': matrix: row 1, column 1 is not finite"},
      {"negative_focal", "camera 'cam_02': matrix: focal length"},
      {"three_distortions", "camera 'cam_02': distortions: expected 4 or 5"},
      {"non_numeric_translation", "camera 'cam_02': translation: 'one' is not a number"},
      {"duplicate_name", "camera 'cam_01' appears twice"},
      {"huge_size", "camera 'cam_01': size: '1.08661e+10' is not a whole number of pixels"},
      {"not_toml", "not valid TOML"},
  };
  int files = 0;
  for (const auto& entry : std::filesystem::directory_iterator(Calib("malformed"))) {
    const std::string stem = entry.path().stem().string();
    const std::string problem = stem.substr(0, stem.find('@'));
    const int line = std::stoi(stem.substr(stem.find('@') + 1));
    SCOPED_TRACE(stem);
    ASSERT_TRUE(field.count(problem));
    try {
      ReadCalibration(entry.path().string());
      ADD_FAILURE() << "no error";
    } catch (const InputError& e) {
      EXPECT_EQ(e.line(), line) << e.what();
      EXPECT_NE(std::string(e.what()).find(field.at(problem)), std::string::npos) << e.what();
      EXPECT_NE(std::string(e.what()).find(entry.path().filename().string()), std::string::npos)
          << e.what();
    }
    ++files;
  }
  EXPECT_EQ(files, static_cast<int>(field.size()));
}

TEST(Calibration, OpenCvErrorsNameTheCameraAndField) {
  test::TempDir dir("opencv_bad");
  std::ofstream(dir.Path("bad.yml"))
      << "%YAML:1.0\n---\nnames:\n  - \"left\"\n"
         "K_left: !!opencv-matrix\n  rows: 2\n  cols: 3\n  dt: d\n"
         "  data: [1000.0, 0.0, 640.0, 0.0, 1000.0, 360.0]\n"
         "R_left: !!opencv-matrix\n  rows: 3\n  cols: 1\n  dt: d\n  data: [0.0, 0.0, 0.0]\n"
         "T_left: !!opencv-matrix\n  rows: 3\n  cols: 1\n  dt: d\n  data: [0.0, 0.0, 2.0]\n";
  try {
    ReadCalibration(dir.Path("bad.yml"));
    FAIL();
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("camera 'left': K_left: expected 3x3, got 2x3"),
              std::string::npos)
        << e.what();
  }
  std::ofstream(dir.Path("other.yml")) << "%YAML:1.0\n---\nfoo: 1\n";
  EXPECT_THROW(ReadCalibration(dir.Path("other.yml")), InputError);
  EXPECT_THROW(ReadCalibration(dir.Path("missing.yml")), InputError);
  EXPECT_THROW(ReadCalibration(dir.Path("rig.txt")), InputError);
}

TEST(Calibration, WriteReadRoundTripIsExact) {
  const Rig rig = ReadCalibration(Calib("pose2sim_calib.toml"));
  test::TempDir dir("roundtrip");
  for (const char* name : {"rig.toml", "rig.yml", "rig.json", "rig.xml"}) {
    WriteCalibration(dir.Path(name), rig);
    const Rig back = ReadCalibration(dir.Path(name));
    ASSERT_EQ(back.size(), rig.size()) << name;
    for (int c = 0; c < rig.size(); ++c) {
      SCOPED_TRACE(name);
      ExpectSameCamera(back.cameras[c], rig.cameras[c], 0.0);
      EXPECT_EQ(back.cameras[c].rotation_rodrigues, rig.cameras[c].rotation_rodrigues);
    }
  }
}

TEST(Calibration, MillimetreFilesConvertBothWays) {
  const Rig rig = test::TestRing(3);
  CalibrationOptions mm;
  mm.file_unit_m = 0.001;
  const std::string text = FormatPose2SimToml(rig, mm.file_unit_m);
  const Rig as_metres = ParseTomlCalibration(text, "mm.toml");
  const Rig as_mm = ParseTomlCalibration(text, "mm.toml", mm);
  for (int c = 0; c < rig.size(); ++c) {
    EXPECT_NEAR((as_metres.cameras[c].translation_m - 1000.0 * rig.cameras[c].translation_m).norm(),
                0.0, 1e-9);
    EXPECT_NEAR((as_mm.cameras[c].translation_m - rig.cameras[c].translation_m).norm(), 0.0, 1e-12);
  }
}

TEST(Calibration, ColumnVectorsAndRotationMatricesAreAccepted) {
  const Rig rig = ReadCalibration(Calib("pose2sim_calib.toml"));
  const Camera& c = rig.cameras[0];
  const Eigen::Matrix3d R = c.Rotation();
  std::ostringstream text;
  text.precision(17);
  text << "[a]\nsize = [640, 480]\nmatrix = [[500.0, 0.0, 320.0], [0.0, 500.0, 240.0], [0.0, 0.0, "
          "1.0]]\n"
       << "distortions = [0.0, 0.0, 0.0, 0.0]\nrotation = [[" << R(0, 0) << ", " << R(0, 1) << ", "
       << R(0, 2) << "], [" << R(1, 0) << ", " << R(1, 1) << ", " << R(1, 2) << "], [" << R(2, 0)
       << ", " << R(2, 1) << ", " << R(2, 2) << "]]\ntranslation = [[0.5], [0.25], [3.0]]\n";
  const Rig parsed = ParseTomlCalibration(text.str(), "inline.toml");
  ASSERT_EQ(parsed.size(), 1);
  EXPECT_EQ(parsed.cameras[0].name, "a");  // no name: the table key
  EXPECT_LT((parsed.cameras[0].Rotation() - R).norm(), 1e-12);
  EXPECT_EQ(parsed.cameras[0].translation_m, Eigen::Vector3d(0.5, 0.25, 3.0));
}

TEST(Calibration, NamesWithQuotesAndControlCharactersSurviveWriting) {
  Rig rig = test::TestRing(2);
  rig.cameras[0].name = "left \"cam\"\\1";
  rig.cameras[1].name = std::string("tab\there\x01");
  rig.cameras.push_back(rig.cameras[0]);
  rig.cameras[2].name = "metadata";
  const Rig back = ParseTomlCalibration(FormatPose2SimToml(rig), "names.toml");
  ASSERT_EQ(back.size(), 3);
  for (int c = 0; c < 3; ++c) EXPECT_EQ(back.cameras[c].name, rig.cameras[c].name);
}

TEST(Calibration, IntegersOfAnySizeAreNumbers) {
  // Found by fuzzing: toml++ will not hand out 2^53 + 1 as a double.
  const Rig rig = ParseTomlCalibration(
      "[a]\nsize = [1920, 1080]\nmatrix = [[1000, 0, 960], [0, 1000, 540], [0, 0, 1]]\n"
      "rotation = [0, 0, 0]\ntranslation = [0, 0, 9007199254740993]\n",
      "big.toml");
  ASSERT_EQ(rig.size(), 1);
  EXPECT_EQ(rig.cameras[0].fx, 1000.0);
  EXPECT_EQ(rig.cameras[0].translation_m.z(), 9007199254740992.0);
}

TEST(Calibration, RaggedMatricesAreErrors) {
  // Found by fuzzing: an empty first row once passed as 3x3.
  for (const char* matrix :
       {"[[], [0, 1000, 540], [0, 0, 1]]", "[[1000, 0, 960], [0, 1000], [0, 0, 1]]",
        "[[1000, 0, 960], 5, [0, 0, 1]]"}) {
    const std::string text = std::string("[a]\nsize = [1920, 1080]\nmatrix = ") + matrix +
                             "\nrotation = [0, 0, 0]\ntranslation = [0, 0, 1]\n";
    EXPECT_THROW(ParseTomlCalibration(text, "ragged.toml"), InputError) << matrix;
  }
}

TEST(Calibration, FormatFromPath) {
  EXPECT_EQ(CalibrationFormatFromPath("a/Calib.TOML"), CalibrationFormat::kToml);
  EXPECT_EQ(CalibrationFormatFromPath("intri.yml"), CalibrationFormat::kOpenCv);
  EXPECT_EQ(CalibrationFormatFromPath("rig.yaml"), CalibrationFormat::kOpenCv);
  EXPECT_THROW(CalibrationFormatFromPath("rig.cfg"), InputError);
  EXPECT_DOUBLE_EQ(LengthUnitFromName("mm"), 0.001);
  EXPECT_THROW(LengthUnitFromName("inch"), InputError);
}

}  // namespace
}  // namespace mocap
