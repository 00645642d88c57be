#include "service/clients/cpp/wire.h"

#include <gtest/gtest.h>

#include "mocap.pb.h"

namespace mocap::wire {
namespace {

TEST(Wire, EncodeThenSplitGivesTopicAndMessageBack) {
  pb::Heartbeat heartbeat;
  heartbeat.set_instance_id(0x1234567890abcdefULL);
  heartbeat.set_last_sequence(42);
  const std::string bytes = EncodeMessage(kTopicHeartbeat, heartbeat);
  ASSERT_EQ(bytes.substr(0, 10), std::string("heartbeat\0", 10));
  const auto view = SplitMessage(bytes.data(), bytes.size());
  ASSERT_TRUE(view.has_value());
  EXPECT_EQ(view->topic, "heartbeat");
  pb::Heartbeat back;
  ASSERT_TRUE(back.ParseFromArray(view->payload.data(), static_cast<int>(view->payload.size())));
  EXPECT_EQ(back.instance_id(), heartbeat.instance_id());
  EXPECT_EQ(back.last_sequence(), 42u);
}

TEST(Wire, EmptyMessageStillCarriesItsTopic) {
  const std::string bytes = EncodeMessage(kTopicFrame, pb::Frame());
  EXPECT_EQ(bytes, std::string("frame\0", 6));
  const auto view = SplitMessage(bytes.data(), bytes.size());
  ASSERT_TRUE(view.has_value());
  EXPECT_EQ(view->topic, "frame");
  EXPECT_TRUE(view->payload.empty());
}

TEST(Wire, FramesWithoutTopicTerminatorAreRejected) {
  const std::string no_nul = "frame-without-terminator";
  EXPECT_FALSE(SplitMessage(no_nul.data(), no_nul.size()).has_value());
  const std::string empty_topic("\0payload", 8);
  EXPECT_FALSE(SplitMessage(empty_topic.data(), empty_topic.size()).has_value());
  const std::string long_topic = std::string(kMaxTopicLength + 1, 'x') + '\0';
  EXPECT_FALSE(SplitMessage(long_topic.data(), long_topic.size()).has_value());
  const std::string longest = std::string(kMaxTopicLength, 'x') + '\0';
  EXPECT_TRUE(SplitMessage(longest.data(), longest.size()).has_value());
  EXPECT_FALSE(SplitMessage(nullptr, 0).has_value());
}

TEST(Wire, SubscriptionsDoNotMatchLongerTopics) {
  const std::string sub = Subscription("frame");
  const std::string frames_topic = std::string("frames") + '\0';
  EXPECT_NE(frames_topic.compare(0, sub.size(), sub), 0);
  const std::string frame_topic = EncodeMessage(kTopicFrame, pb::Frame());
  EXPECT_EQ(frame_topic.compare(0, sub.size(), sub), 0);
  EXPECT_EQ(SkeletonTopic("actor"), "skeleton/actor");
}

}  // namespace
}  // namespace mocap::wire
