#include "service/sources/zmq_source.h"

#include <spdlog/spdlog.h>

#include <set>
#include <zmq.hpp>

#include "service/clock.h"
#include "service/sources/kp2d_zmq.h"

namespace mocap {

ZmqSource::ZmqSource(const ZmqInputConfig& config, const Rig& rig, const KeypointLayout& layout,
                     double fps)
    : config_(config), rig_(rig), layout_(layout), fps_(fps) {}

void ZmqSource::Run(const SourceContext& ctx) {
  zmq::socket_t sub(*ctx.zmq, zmq::socket_type::sub);
  sub.set(zmq::sockopt::linger, 0);
  sub.set(zmq::sockopt::rcvhwm, config_.receive_hwm);
  // A hard cap far above the soft limit: a peer sending more is disconnected by ZeroMQ
  // before the message is buffered; between the two the message is counted as oversized.
  sub.set(zmq::sockopt::maxmsgsize, config_.max_message_bytes * 16);
  sub.set(zmq::sockopt::heartbeat_ivl, 1000);
  sub.set(zmq::sockopt::heartbeat_timeout, 3000);
  sub.set(zmq::sockopt::reconnect_ivl, 100);
  sub.set(zmq::sockopt::reconnect_ivl_max, 2000);
  std::set<std::string> endpoints;
  for (const ZmqCameraInput& camera : config_.cameras) {
    sub.set(zmq::sockopt::subscribe, KeypointTopic(camera.name) + std::string(1, '\0'));
    if (endpoints.insert(camera.endpoint).second) sub.connect(camera.endpoint);
  }
  DecoderOptions options;
  options.log_sink = [](const std::string& line) { spdlog::warn("detector input: {}", line); };
  Keypoints2DDecoder decoder(rig_, layout_, options);
  std::unique_ptr<InputEvent> event;
  zmq::message_t message;
  while (!ctx.stopped()) {
    zmq::pollitem_t items[] = {{sub.handle(), 0, ZMQ_POLLIN, 0}};
    zmq::poll(items, 1, std::chrono::milliseconds(100));
    while (sub.recv(message, zmq::recv_flags::dontwait)) {
      const int64_t now = MonotonicNs();
      if (static_cast<int64_t>(message.size()) > config_.max_message_bytes) {
        ctx.stats->oversized.fetch_add(1);
        continue;
      }
      std::string_view topic, payload;
      if (!SplitTopic(std::string_view(static_cast<const char*>(message.data()), message.size()),
                      &topic, &payload) ||
          topic.substr(0, kKeypointTopicPrefix.size()) != kKeypointTopicPrefix) {
        ctx.stats->malformed.fetch_add(1);
        continue;
      }
      if (!event) event = ctx.pool->Acquire();
      const InputStats before = decoder.stats();
      if (!decoder.Decode(payload.data(), payload.size(), now, &event->camera)) {
        const InputStats& after = decoder.stats();
        auto grew = [&](DropReason r) { return after.dropped_for(r) > before.dropped_for(r); };
        if (grew(DropReason::kMalformed))
          ctx.stats->malformed.fetch_add(1);
        else if (grew(DropReason::kWrongLayout) || grew(DropReason::kWrongSize))
          ctx.stats->wrong_layout.fetch_add(1);
        else
          ctx.stats->invalid.fetch_add(1);
        continue;
      }
      const std::string_view topic_camera = topic.substr(kKeypointTopicPrefix.size());
      if (rig_.cameras[event->camera.camera].name != topic_camera) {
        ctx.stats->invalid.fetch_add(1);
        continue;
      }
      event->kind = InputEvent::Kind::kCamera;
      ctx.PushNow(std::move(event));
    }
  }
}

}  // namespace mocap
