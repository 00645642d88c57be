// OpenPose JSON folders (a take recorded by real detectors) -> mocapd.
#include "service/sources/openpose_source.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <optional>

#include "capture/openpose_json.h"
#include "service/clients/cpp/client.h"
#include "service/daemon.h"
#include "service/sources/synthetic_source.h"
#include "tests/service/daemon_fixture.h"
#include "tests/service/test_util.h"

namespace mocap {
namespace {

TEST(OpenPoseSource, PlaysATakeThroughThePipeline) {
  // A take: the synthetic rig's views written as OpenPose files, one <camera>_json folder each.
  Config config = test::SyntheticConfig();
  config.input.synthetic.detector = SynthDetector::kWhite;  // the take's figures are the white rig's
  auto rig = MakeSyntheticRig(config.input.synthetic, config.skeleton.keypoint_map, 0);
  const std::string dir = test::TempDir("openpose");
  WriteCalibration(dir + "/Calib.toml", rig->rig());
  SynthFrame frame;
  const int frames = 40;
  for (int f = 0; f < frames; ++f) {
    ASSERT_TRUE(rig->Next(&frame));
    for (const CameraFrame2D& view : frame.views) {
      const std::string camera = rig->rig().cameras[view.camera].name;
      std::filesystem::create_directories(dir + "/pose/" + camera + "_json");
      WriteOpenPoseJson(
          dir + "/pose/" + camera + "_json/" + OpenPoseFileName(camera, frame.frame_number), view);
    }
  }
  config.input.source = SourceKind::kOpenPose;
  config.input.calibration = dir + "/Calib.toml";
  config.input.openpose.dir = dir + "/pose";
  config.input.openpose.realtime = false;
  config.pipeline.output_queue = 1;  // the publisher lags the pipeline often: it must wait, not drop
  Daemon daemon(config);
  daemon.Bind();
  Client client(test::ClientFor(daemon));
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  daemon.Start();
  std::vector<pb::Frame> received;
  ASSERT_TRUE(test::WaitFor([&] {
    while (auto e = client.Next(10))
      if (e->kind == ClientEvent::kFrame) received.push_back(*e->frame);
    return daemon.finished();
  }));
  EXPECT_EQ(daemon.stats().camera_frames.load(), static_cast<uint64_t>(frames * 8));
  EXPECT_EQ(daemon.stats().sets.load(), static_cast<uint64_t>(frames));
  EXPECT_EQ(daemon.stats().incomplete_sets.load(), 0u);  // offline: nothing times out
  EXPECT_EQ(daemon.stats().input_queue_drops.load(), 0u);
  EXPECT_EQ(daemon.stats().output_queue_drops.load(), 0u);
  // Every frame of the take was published (the subscriber may have missed some: as fast as
  // possible outruns the small send high-water mark), the last one last.
  const std::optional<pb::Status> status = client.Status(2000);
  ASSERT_TRUE(status.has_value());
  EXPECT_EQ(status->last_sequence(), static_cast<uint64_t>(frames));
  EXPECT_EQ(status->stats().frames_out(), static_cast<uint64_t>(frames));
  ASSERT_FALSE(received.empty());
  for (const pb::Frame& f : received) {
    ASSERT_EQ(f.subjects_size(), 1);
    EXPECT_EQ(f.subjects(0).views(), 8u);
    EXPECT_NE(f.subjects(0).tracking(), pb::TRACKING_LOST);
    EXPECT_LT(f.subjects(0).reprojection_error_px(), 5.0f);
  }
  EXPECT_EQ(client.info().source(), "openpose");
}

TEST(OpenPoseSource, FoldersThatDoNotMatchTheCalibrationNameTheField) {
  Config config = test::SyntheticConfig();
  auto rig = MakeSyntheticRig(config.input.synthetic, config.skeleton.keypoint_map, 0);
  const std::string dir = test::TempDir("openpose_bad");
  WriteCalibration(dir + "/Calib.toml", rig->rig());
  std::filesystem::create_directories(dir + "/pose/somebody_json");
  config.input.source = SourceKind::kOpenPose;
  config.input.calibration = dir + "/Calib.toml";
  config.input.openpose.dir = dir + "/pose";
  try {
    Daemon daemon(config);
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("field 'input.openpose.dir'"), std::string::npos)
        << e.what();
  }
}

}  // namespace
}  // namespace mocap
