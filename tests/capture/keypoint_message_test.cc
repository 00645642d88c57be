#include "capture/keypoint_message.h"

#include <gtest/gtest.h>

#include <cmath>

#include "mocap.pb.h"
#include "tests/capture/test_util.h"

namespace mocap {
namespace {

CameraFrame2D SomeFrame(const KeypointLayout& layout, int camera, int people) {
  CameraFrame2D f;
  f.camera = camera;
  f.frame_number = 42;
  f.capture_time_ns = 1'000'000'123;
  f.Resize(&layout, people);
  for (int p = 0; p < people; ++p) {
    Span<Keypoint2D> kp = f.person(p);
    for (int k = 0; k < layout.size(); ++k)
      kp[k] = Keypoint2D{100.0f + 10 * k + p, 200.0f + 5 * k, 0.5f + 0.01f * k};
    f.track_ids[p] = 7 + p;
  }
  f.person(0)[3] = Keypoint2D{};  // missing
  return f;
}

class Keypoints2DDecoderTest : public ::testing::Test {
 protected:
  Rig rig_ = test::TestRing(4);
  std::vector<std::string> lines_;
  Keypoints2DDecoder decoder_{
      rig_, Halpe26(),
      DecoderOptions{2.0, [this](const std::string& l) { lines_.push_back(l); }, 1'000'000'000}};
  CameraFrame2D out_;

  pb::Keypoints2D Message() {
    pb::Keypoints2D m;
    ToMessage(SomeFrame(Halpe26(), 2, 2), rig_, &m);
    return m;
  }
  bool DecodeMessage(const pb::Keypoints2D& m, int64_t now = 5) {
    const std::string bytes = m.SerializeAsString();
    return decoder_.Decode(bytes.data(), bytes.size(), now, &out_);
  }
};

TEST_F(Keypoints2DDecoderTest, RoundTripKeepsEverything) {
  const CameraFrame2D in = SomeFrame(Halpe26(), 2, 2);
  const std::string bytes = SerializeKeypoints2D(in, rig_);
  ASSERT_TRUE(decoder_.Decode(bytes.data(), bytes.size(), 77, &out_));
  EXPECT_EQ(out_.camera, 2);
  EXPECT_EQ(out_.frame_number, 42);
  EXPECT_EQ(out_.capture_time_ns, 1'000'000'123);
  EXPECT_EQ(out_.arrival_time_ns, 77);
  EXPECT_EQ(out_.layout, &Halpe26());
  ASSERT_EQ(out_.num_people, 2);
  EXPECT_EQ(out_.track_ids, in.track_ids);
  for (size_t i = 0; i < in.keypoints.size(); ++i) {
    EXPECT_EQ(out_.keypoints[i].x, in.keypoints[i].x);
    EXPECT_EQ(out_.keypoints[i].y, in.keypoints[i].y);
    EXPECT_EQ(out_.keypoints[i].confidence, in.keypoints[i].confidence);
  }
  EXPECT_FALSE(out_.person(0)[3].detected());
  EXPECT_EQ(decoder_.stats().accepted, 1u);
  EXPECT_EQ(decoder_.stats().total_dropped(), 0u);
  EXPECT_TRUE(lines_.empty());
}

TEST_F(Keypoints2DDecoderTest, MalformedMessagesAreCountedAndDropped) {
  const std::string garbage = "\xff\xff\xff\xff not protobuf";
  EXPECT_FALSE(decoder_.Decode(garbage.data(), garbage.size(), 1, &out_));
  pb::Keypoints2D m = Message();
  m.set_camera("cam_99");
  EXPECT_FALSE(DecodeMessage(m));
  m = Message();
  m.set_layout("COCO_17");
  EXPECT_FALSE(DecodeMessage(m));
  m = Message();
  m.mutable_people(1)->mutable_keypoints()->RemoveLast();
  EXPECT_FALSE(DecodeMessage(m));
  m = Message();
  m.mutable_people(0)->set_keypoints(10, std::nanf(""));
  EXPECT_FALSE(DecodeMessage(m));
  m = Message();
  m.mutable_people(0)->set_keypoints(11, INFINITY);
  EXPECT_FALSE(DecodeMessage(m));
  m = Message();
  m.mutable_people(0)->set_keypoints(2, -0.5f);  // a negative confidence
  EXPECT_FALSE(DecodeMessage(m));
  m = Message();
  m.set_image_width(1280);
  EXPECT_FALSE(DecodeMessage(m));

  const InputStats& s = decoder_.stats();
  EXPECT_EQ(s.accepted, 0u);
  EXPECT_EQ(s.dropped_for(DropReason::kMalformed), 1u);
  EXPECT_EQ(s.dropped_for(DropReason::kUnknownCamera), 1u);
  EXPECT_EQ(s.dropped_for(DropReason::kWrongLayout), 1u);
  EXPECT_EQ(s.dropped_for(DropReason::kWrongSize), 1u);
  EXPECT_EQ(s.dropped_for(DropReason::kBadValue), 3u);
  EXPECT_EQ(s.dropped_for(DropReason::kImageSize), 1u);
  EXPECT_EQ(s.total_dropped(), 8u);
  // Every drop happened within one second: one log line.
  ASSERT_EQ(lines_.size(), 1u);
  EXPECT_NE(lines_[0].find("malformed"), std::string::npos) << lines_[0];

  // A good message after all that still goes through.
  EXPECT_TRUE(DecodeMessage(Message()));
}

TEST_F(Keypoints2DDecoderTest, EmptyLayoutNameAndNoPeopleAreFine) {
  pb::Keypoints2D m = Message();
  m.clear_layout();
  EXPECT_TRUE(DecodeMessage(m));
  m.clear_people();
  ASSERT_TRUE(DecodeMessage(m));
  EXPECT_EQ(out_.num_people, 0);
}

TEST_F(Keypoints2DDecoderTest, OutOfImageKeypointsBecomeMissing) {
  pb::Keypoints2D m = Message();
  m.mutable_people(0)->set_keypoints(3 * 5, -40.0f);  // x far left
  m.mutable_people(0)->set_keypoints(3 * 6 + 1,
                                     1081.0f);  // y just below the last row, within the margin
  m.mutable_people(1)->set_keypoints(3 * 7 + 1, 5000.0f);  // y far below
  ASSERT_TRUE(DecodeMessage(m));
  EXPECT_FALSE(out_.person(0)[5].detected());
  EXPECT_TRUE(out_.person(0)[6].detected());
  EXPECT_FALSE(out_.person(1)[7].detected());
  EXPECT_TRUE(out_.person(1)[8].detected());
  EXPECT_EQ(decoder_.stats().keypoints_out_of_image, 2u);
}

TEST(RateLimitedLog, OneLinePerIntervalCountingTheRest) {
  std::vector<std::string> lines;
  RateLimitedLog log([&](const std::string& l) { lines.push_back(l); }, 1000);
  for (int t = 0; t < 100; ++t) log.Log(t, "drop");
  EXPECT_EQ(lines.size(), 1u);
  log.Log(1000, "drop");
  ASSERT_EQ(lines.size(), 2u);
  EXPECT_NE(lines[1].find("99 more"), std::string::npos) << lines[1];
  log.Log(1500, "drop");
  EXPECT_EQ(lines.size(), 2u);
  EXPECT_EQ(log.suppressed(), 1u);
}

}  // namespace
}  // namespace mocap
