// Framing of mocapd's PUB messages: ONE ZeroMQ frame per message, `topic` + '\0' + protobuf
// bytes. The 0 byte ends the topic, so a subscription to "frame\0" never matches "frames"
// and a "latest only" (ZMQ_CONFLATE) subscriber still sees whole messages.
#pragma once

#include <cstddef>
#include <optional>
#include <string>
#include <string_view>

namespace google::protobuf {
class MessageLite;
}

namespace mocap::wire {

inline constexpr std::string_view kTopicInfo = "info";
inline constexpr std::string_view kTopicFrame = "frame";
inline constexpr std::string_view kTopicHeartbeat = "heartbeat";
inline constexpr std::string_view kTopicSubject = "subject";  // SubjectEvent
inline constexpr std::string_view kTopicSkeletonPrefix = "skeleton/";
// A topic longer than this is malformed.
inline constexpr size_t kMaxTopicLength = 255;

std::string SkeletonTopic(std::string_view subject);

// The ZeroMQ subscription that matches exactly `topic` (topic + '\0'). A prefix such as
// "skeleton/" (without the 0 byte) matches every skeleton topic.
std::string Subscription(std::string_view topic);

// Writes topic + '\0' + serialized message into *out, reusing its capacity.
void EncodeMessage(std::string_view topic, const google::protobuf::MessageLite& message,
                   std::string* out);
std::string EncodeMessage(std::string_view topic, const google::protobuf::MessageLite& message);

struct MessageView {
  std::string_view topic;
  std::string_view payload;  // protobuf bytes
};

// Splits one received frame; empty when it holds no '\0' within kMaxTopicLength + 1 bytes or
// the topic is empty. The views point into `data`.
std::optional<MessageView> SplitMessage(const void* data, size_t size);

}  // namespace mocap::wire
