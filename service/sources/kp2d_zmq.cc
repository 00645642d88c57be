#include "service/sources/kp2d_zmq.h"

#include <chrono>

#include "mocap.pb.h"

namespace mocap {

std::string KeypointTopic(std::string_view camera) {
  return std::string(kKeypointTopicPrefix) + std::string(camera);
}

std::string JoinTopic(std::string_view topic, std::string_view payload) {
  std::string frame;
  frame.reserve(topic.size() + 1 + payload.size());
  frame.append(topic);
  frame.push_back('\0');
  frame.append(payload);
  return frame;
}

bool SplitTopic(std::string_view frame, std::string_view* topic, std::string_view* payload) {
  const size_t zero = frame.find('\0');
  if (zero == std::string_view::npos) return false;
  *topic = frame.substr(0, zero);
  *payload = frame.substr(zero + 1);
  return true;
}

int64_t SteadyNowNs() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

KeypointPublisher::KeypointPublisher(zmq::context_t& context, const std::string& endpoint,
                                     int send_hwm)
    : socket_(context, zmq::socket_type::pub), message_(std::make_unique<pb::Keypoints2D>()) {
  socket_.set(zmq::sockopt::sndhwm, send_hwm);
  socket_.set(zmq::sockopt::linger, 200);
  socket_.bind(endpoint);
}

KeypointPublisher::~KeypointPublisher() = default;

bool KeypointPublisher::Publish(std::string_view topic, std::string_view payload) {
  buffer_.clear();
  buffer_.append(topic);
  buffer_.push_back('\0');
  buffer_.append(payload);
  return socket_.send(zmq::buffer(buffer_), zmq::send_flags::dontwait).has_value();
}

bool KeypointPublisher::PublishFrame(const CameraFrame2D& frame, const Rig& rig) {
  ToMessage(frame, rig, message_.get());
  buffer_.clear();
  buffer_.append(kKeypointTopicPrefix);
  buffer_.append(rig.cameras[frame.camera].name);
  buffer_.push_back('\0');
  const size_t header = buffer_.size();
  buffer_.resize(header + message_->ByteSizeLong());
  message_->SerializeWithCachedSizesToArray(reinterpret_cast<uint8_t*>(&buffer_[header]));
  return socket_.send(zmq::buffer(buffer_), zmq::send_flags::dontwait).has_value();
}

KeypointSubscriber::KeypointSubscriber(zmq::context_t& context, const std::string& endpoint,
                                       Keypoints2DDecoder& decoder, std::function<int64_t()> clock)
    : socket_(context, zmq::socket_type::sub), decoder_(decoder), clock_(std::move(clock)) {
  socket_.set(zmq::sockopt::linger, 0);
  for (const Camera& c : decoder.rig().cameras) {
    const std::string prefix = KeypointTopic(c.name) + std::string(1, '\0');
    socket_.set(zmq::sockopt::subscribe, zmq::buffer(prefix));
  }
  socket_.connect(endpoint);
}

KeypointSubscriber::Result KeypointSubscriber::Receive(int timeout_ms, CameraFrame2D* frame) {
  if (timeout_ms > 0) {
    zmq::pollitem_t item{socket_.handle(), 0, ZMQ_POLLIN, 0};
    if (zmq::poll(&item, 1, std::chrono::milliseconds(timeout_ms)) == 0) return Result::kTimeout;
  }
  if (!socket_.recv(message_, zmq::recv_flags::dontwait)) return Result::kTimeout;
  const int64_t arrival = clock_();
  std::string_view topic, payload;
  if (!SplitTopic(std::string_view(static_cast<const char*>(message_.data()), message_.size()),
                  &topic, &payload)) {
    ++frames_without_topic_;
    return Result::kDropped;
  }
  return decoder_.Decode(payload.data(), payload.size(), arrival, frame) ? Result::kFrame
                                                                         : Result::kDropped;
}

}  // namespace mocap
