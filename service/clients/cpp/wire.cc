#include "service/clients/cpp/wire.h"

#include <google/protobuf/message_lite.h>

#include <cstring>

namespace mocap::wire {

std::string SkeletonTopic(std::string_view subject) {
  return std::string(kTopicSkeletonPrefix) + std::string(subject);
}

std::string Subscription(std::string_view topic) {
  std::string s(topic);
  s.push_back('\0');
  return s;
}

void EncodeMessage(std::string_view topic, const google::protobuf::MessageLite& message,
                   std::string* out) {
  out->assign(topic.data(), topic.size());
  out->push_back('\0');
  // AppendToString keeps what is already there (the topic) and serializes deterministically for
  // messages without maps, which is all of mocap.proto.
  message.AppendToString(out);
}

std::string EncodeMessage(std::string_view topic, const google::protobuf::MessageLite& message) {
  std::string out;
  EncodeMessage(topic, message, &out);
  return out;
}

std::optional<MessageView> SplitMessage(const void* data, size_t size) {
  // An empty ZeroMQ message may have no buffer at all, and memchr must not see a null pointer.
  if (size == 0 || data == nullptr) return std::nullopt;
  const char* bytes = static_cast<const char*>(data);
  const size_t search = size < kMaxTopicLength + 1 ? size : kMaxTopicLength + 1;
  const void* nul = std::memchr(bytes, '\0', search);
  if (nul == nullptr) return std::nullopt;
  const size_t topic_size = static_cast<const char*>(nul) - bytes;
  if (topic_size == 0) return std::nullopt;
  return MessageView{std::string_view(bytes, topic_size),
                     std::string_view(bytes + topic_size + 1, size - topic_size - 1)};
}

}  // namespace mocap::wire
