// The only file that includes websocketpp and asio.
#define ASIO_STANDALONE
#define _WEBSOCKETPP_CPP11_STL_

#include "service/output/viewer/viewer_server.h"

#include <spdlog/spdlog.h>

#include <atomic>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <map>
#include <mutex>
#include <set>
#include <sstream>
#include <thread>
#include <variant>
#include <vector>
#include <websocketpp/config/asio_no_tls.hpp>
#include <websocketpp/server.hpp>

#include "ik/input_error.h"
#include "service/clock.h"
#include "service/data_paths.h"
#include "service/output/viewer/viewer_request.h"

namespace mocap {
namespace {

using WsServer = websocketpp::server<websocketpp::config::asio>;
using websocketpp::connection_hdl;

constexpr size_t kMaxWebFileBytes = 16 << 20;
constexpr int64_t kStatusIntervalMs = 1000;

}  // namespace

class ViewerServer::Impl {
 public:
  // A subject change from the publisher, or a frame that came before one.
  using Change = std::variant<pb::Frame, pb::SkeletonDef, pb::SubjectEvent, pb::ServerInfo>;

  Impl(const ViewerConfig& config, std::function<pb::Status()> status)
      : config_(config), status_(std::move(status)) {}

  // ---- set-up (any thread, before or after Start) ----
  void SetInfo(const pb::ServerInfo& info) {
    std::lock_guard<std::mutex> lock(intro_mutex_);
    info_message_ = ViewerInfoMessage(info);
  }
  void SetSkeleton(const pb::SkeletonDef& def) {
    std::lock_guard<std::mutex> lock(intro_mutex_);
    skeleton_messages_[def.subject()] = ViewerSkeletonMessage(def);
    new_skeletons_.push_back(def);
  }
  void SetCameras(const Rig& rig, const Eigen::Quaterniond& wire_from_world) {
    std::lock_guard<std::mutex> lock(intro_mutex_);
    cameras_message_ = ViewerCamerasMessage(rig, wire_from_world);
  }

  void Bind() {
    ReadWebRoot();
    std::string host;
    int port = 0;
    if (!SplitListenAddress(config_.listen, &host, &port))
      throw InputError("viewer",
                       "field 'viewer.listen': '" + config_.listen + "' is not HOST:PORT");
    asio::error_code ec;
    const asio::ip::address address =
        asio::ip::make_address(host == "localhost" ? "127.0.0.1" : host, ec);
    if (ec)
      throw InputError("viewer", "field 'viewer.listen': '" + host + "' is not an IP address");
    server_.clear_access_channels(websocketpp::log::alevel::all);
    server_.clear_error_channels(websocketpp::log::elevel::all);
    server_.init_asio(&io_);
    server_.set_reuse_addr(true);
    server_.set_max_message_size(kMaxViewerMessageBytes);
    server_.set_max_http_body_size(kMaxViewerMessageBytes);
    server_.set_open_handshake_timeout(2000);
    server_.set_close_handshake_timeout(500);
    server_.set_validate_handler([this](connection_hdl h) { return Validate(h); });
    server_.set_open_handler([this](connection_hdl h) { Open(h); });
    server_.set_close_handler([this](connection_hdl h) { Close(h); });
    server_.set_fail_handler([this](connection_hdl h) { Fail(h); });
    server_.set_http_handler([this](connection_hdl h) { Http(h); });
    // Frames are small and go one at a time: without TCP_NODELAY, Nagle holds one back until the
    // client's delayed ACK (up to 40 ms), and frames arrive in pairs.
    server_.set_socket_init_handler([](connection_hdl, asio::ip::tcp::socket& socket) {
      asio::error_code ignored;
      socket.set_option(asio::ip::tcp::no_delay(true), ignored);
    });
    server_.set_message_handler(
        [this](connection_hdl h, WsServer::message_ptr m) { Message(h, std::move(m)); });
    websocketpp::lib::error_code listen_ec;
    server_.listen(asio::ip::tcp::endpoint(address, static_cast<uint16_t>(port)), listen_ec);
    if (listen_ec)
      throw InputError("viewer", "field 'viewer.listen': cannot listen on " + config_.listen +
                                     ": " + listen_ec.message());
    const asio::ip::tcp::endpoint local = server_.get_local_endpoint(ec);
    port_ = ec ? port : local.port();
    host_ = host.find(':') != std::string::npos ? "[" + host + "]" : host;
    server_.start_accept(listen_ec);
    if (listen_ec)
      throw InputError("viewer", "field 'viewer.listen': cannot accept on " + config_.listen +
                                     ": " + listen_ec.message());
    bound_ = true;
  }

  int port() const { return port_; }
  std::string url() const { return "http://" + host_ + ":" + std::to_string(port_) + "/"; }

  void Start() {
    MOCAP_CHECK(bound_ && !thread_.joinable());
    status_timer_ = std::make_unique<asio::steady_timer>(io_);
    ScheduleStatus();
    thread_ = std::thread([this] {
      try {
        io_.run();
      } catch (const std::exception& e) {
        spdlog::error("viewer: {}", e.what());
      }
    });
  }

  void Stop() {
    if (!thread_.joinable()) return;
    asio::post(io_, [this] {
      stopping_ = true;
      websocketpp::lib::error_code ec;
      server_.stop_listening(ec);
      if (status_timer_) status_timer_->cancel();
      for (const connection_hdl& h : clients_)
        server_.close(h, websocketpp::close::status::going_away, "mocapd stopping", ec);
    });
    // Close handshakes take at most the close timeout; then whatever is left is cut.
    for (int i = 0; i < 100 && clients_count_.load() > 0; ++i)
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    io_.stop();
    thread_.join();
  }

  // Subject changes: taken on the viewer's thread in the order they came, a frame still
  // waiting in the slot before them (it precedes them on the wire).
  void OnChange(Change change) {
    bool post;
    {
      std::lock_guard<std::mutex> lock(frame_mutex_);
      if (have_pending_) {
        changes_.emplace_back(std::move(pending_));
        pending_ = pb::Frame();
        have_pending_ = false;
      }
      changes_.push_back(std::move(change));
      post = !posted_;
      posted_ = true;
    }
    if (post) asio::post(io_, [this] { SendFrame(); });
  }

  void OnFrame(const pb::Frame& frame) {
    if (clients_count_.load(std::memory_order_relaxed) == 0) return;  // nobody watches: free
    bool post;
    {
      std::lock_guard<std::mutex> lock(frame_mutex_);
      // At most viewer.max_fps, on the frames' own clock (capture time): a frame closer than
      // 3/4 of the period to the last one taken waits out, so a stream at the cap (or below)
      // passes whole despite its jitter, and one at twice the cap gives every other frame.
      if (config_.max_fps > 0) {
        const int64_t t = frame.capture_time_ns();
        const double min_gap_ns = 0.75e9 / config_.max_fps;
        if (last_taken_ns_ >= 0 && t >= last_taken_ns_ && t - last_taken_ns_ < min_gap_ns) {
          over_rate_.fetch_add(1);
          return;
        }
        last_taken_ns_ = t;
      }
      if (have_pending_) dropped_.fetch_add(clients_count_.load());  // the previous one, unsent
      pending_.CopyFrom(frame);
      have_pending_ = true;
      post = !posted_;
      posted_ = true;
    }
    if (post) asio::post(io_, [this] { SendFrame(); });
  }

  ViewerCounters counters() const {
    ViewerCounters c;
    c.clients = clients_count_.load();
    c.frames_sent = sent_.load();
    c.frames_dropped = dropped_.load();
    c.frames_over_rate = over_rate_.load();
    c.refused_connections = refused_.load();
    c.malformed_messages = malformed_.load();
    c.http_requests = http_requests_.load();
    c.bad_requests = bad_requests_.load();
    return c;
  }

 private:
  void ReadWebRoot() {
    const std::string root = config_.web_root.empty() ? BundledWebDir() : config_.web_root;
    std::error_code ec;
    for (const auto& entry : std::filesystem::directory_iterator(root, ec)) {
      const std::string name = entry.path().filename().string();
      if (!entry.is_regular_file(ec) || !RequestedFile("/" + name)) continue;
      if (entry.file_size(ec) > kMaxWebFileBytes) continue;
      std::ifstream in(entry.path(), std::ios::binary);
      std::ostringstream text;
      text << in.rdbuf();
      files_[name] = text.str();
    }
    if (ec || files_.count("index.html") == 0)
      throw InputError("viewer", "field 'viewer.web_root': no index.html in '" + root + "'" +
                                     (ec ? ": " + ec.message() : ""));
  }

  // ---- the viewer's thread from here on ----
  bool Validate(connection_hdl h) {
    WsServer::connection_ptr con = server_.get_con_from_hdl(h);
    if (con->get_resource() != "/ws") {
      con->set_status(websocketpp::http::status_code::not_found);
      return false;  // counted by Fail
    }
    if (stopping_ || clients_.size() >= static_cast<size_t>(config_.max_clients)) {
      refused_.fetch_add(1);
      con->set_status(websocketpp::http::status_code::service_unavailable);
      return false;
    }
    return true;
  }

  void SendIntro(connection_hdl h) {
    std::vector<std::string> messages;
    {
      std::lock_guard<std::mutex> lock(intro_mutex_);
      if (!info_message_.empty()) messages.push_back(info_message_);
      for (const auto& [subject, text] : skeleton_messages_) messages.push_back(text);
      if (!cameras_message_.empty()) messages.push_back(cameras_message_);
    }
    if (!status_message_.empty()) messages.push_back(status_message_);
    for (const std::string& m : messages) Send(h, m);
  }

  void Open(connection_hdl h) {
    clients_.insert(h);
    clients_count_ = clients_.size();
    SendIntro(h);
  }

  void Close(connection_hdl h) {
    WsServer::connection_ptr con = server_.get_con_from_hdl(h);
    const auto code = con->get_local_close_code();
    // Frames the server refused: too long, bad framing, invalid UTF-8 in a text message.
    if (code == websocketpp::close::status::message_too_big ||
        code == websocketpp::close::status::protocol_error ||
        code == websocketpp::close::status::invalid_payload)
      malformed_.fetch_add(1);
    clients_.erase(h);
    clients_count_ = clients_.size();
  }

  void Fail(connection_hdl h) {
    WsServer::connection_ptr con = server_.get_con_from_hdl(h);
    // Refusals over max_clients were counted already; everything else is a bad request
    // (malformed HTTP, a WebSocket handshake elsewhere than /ws, a timeout before the request).
    if (con->get_response_code() != websocketpp::http::status_code::service_unavailable)
      bad_requests_.fetch_add(1);
  }

  void Http(connection_hdl h) {
    http_requests_.fetch_add(1);
    WsServer::connection_ptr con = server_.get_con_from_hdl(h);
    const std::string& method = con->get_request().get_method();
    const std::optional<std::string> file = RequestedFile(con->get_resource());
    const auto found = file ? files_.find(*file) : files_.end();
    if (method != "GET" && method != "HEAD") {
      bad_requests_.fetch_add(1);
      con->set_status(websocketpp::http::status_code::method_not_allowed);
      con->append_header("Allow", "GET, HEAD");
      return;
    }
    if (found == files_.end()) {
      bad_requests_.fetch_add(1);
      con->set_status(websocketpp::http::status_code::not_found);
      con->set_body("not found\n");
      con->append_header("Content-Type", "text/plain; charset=utf-8");
      return;
    }
    con->set_status(websocketpp::http::status_code::ok);
    con->append_header("Content-Type", ContentTypeOf(found->first));
    con->append_header("Cache-Control", "no-cache");
    if (method == "GET") con->set_body(found->second);
  }

  void Message(connection_hdl h, WsServer::message_ptr message) {
    std::string error;
    std::optional<ViewerRequest> request;
    if (message->get_opcode() != websocketpp::frame::opcode::text)
      error = "binary messages are not understood";
    else
      request = ParseViewerMessage(message->get_payload(), &error);
    if (!request) {
      malformed_.fetch_add(1);
      Send(h, ViewerErrorMessage(error));
      return;
    }
    switch (request->kind) {
      case ViewerRequest::Kind::kHello:
        SendIntro(h);
        break;
      case ViewerRequest::Kind::kPing:
        Send(h, ViewerPongMessage(request->id, RealtimeNs()));
        break;
    }
  }

  // Sends unless the client is behind by more than `limit` bytes; true when sent.
  bool Send(connection_hdl h, const std::string& text, size_t limit = SIZE_MAX) {
    websocketpp::lib::error_code ec;
    WsServer::connection_ptr con = server_.get_con_from_hdl(h, ec);
    if (ec || con->get_state() != websocketpp::session::state::open) return false;
    if (con->get_buffered_amount() > limit) return false;
    ec = con->send(text, websocketpp::frame::opcode::text);
    return !ec;
  }

  // Takes what waits (subject changes, then the latest frame) and sends it.
  void SendFrame() {
    bool have_frame;
    {
      std::lock_guard<std::mutex> lock(frame_mutex_);
      posted_ = false;
      working_changes_.swap(changes_);
      have_frame = have_pending_;
      if (have_frame) working_.Swap(&pending_);
      have_pending_ = false;
    }
    {
      std::lock_guard<std::mutex> lock(intro_mutex_);
      for (const pb::SkeletonDef& def : new_skeletons_) encoder_.SetSkeleton(def);
      new_skeletons_.clear();
    }
    for (Change& change : working_changes_) Apply(change);
    working_changes_.clear();
    if (have_frame) SendFrameText(working_);
  }

  // Updates the encoder and what a new client's intro holds, and tells every client now.
  void Apply(Change& change) {
    std::string text;
    if (auto* frame = std::get_if<pb::Frame>(&change)) {
      SendFrameText(*frame);
      return;
    }
    if (auto* def = std::get_if<pb::SkeletonDef>(&change)) {
      encoder_.SetSkeleton(*def);
      text = ViewerSkeletonMessage(*def);
      std::lock_guard<std::mutex> lock(intro_mutex_);
      skeleton_messages_[def->subject()] = text;
    } else if (auto* event = std::get_if<pb::SubjectEvent>(&change)) {
      if (event->kind() == pb::SubjectEvent::LOST) {
        encoder_.RemoveSkeleton(event->subject());
        std::lock_guard<std::mutex> lock(intro_mutex_);
        skeleton_messages_.erase(event->subject());
      }
      text = ViewerSubjectMessage(*event);
    } else if (auto* info = std::get_if<pb::ServerInfo>(&change)) {
      text = ViewerInfoMessage(*info);
      std::lock_guard<std::mutex> lock(intro_mutex_);
      info_message_ = text;
    }
    for (const connection_hdl& h : clients_) Send(h, text);
  }

  void SendFrameText(const pb::Frame& frame) {
    if (clients_.empty()) return;
    encoder_.Encode(frame, &frame_text_);
    // A client with more than two frames still unsent is behind: it misses this one.
    const size_t limit = 2 * frame_text_.size() + 4096;
    for (const connection_hdl& h : clients_) {
      if (Send(h, frame_text_, limit))
        sent_.fetch_add(1);
      else
        dropped_.fetch_add(1);
    }
  }

  void ScheduleStatus() {
    status_timer_->expires_after(std::chrono::milliseconds(kStatusIntervalMs));
    status_timer_->async_wait([this](const asio::error_code& ec) {
      if (ec || stopping_) return;
      if (!clients_.empty() && status_) {
        status_message_ = ViewerStatusMessage(status_(), counters());
        for (const connection_hdl& h : clients_) Send(h, status_message_, 1 << 20);
      }
      ScheduleStatus();
    });
  }

  ViewerConfig config_;
  std::function<pb::Status()> status_;
  asio::io_context io_;
  WsServer server_;
  std::thread thread_;
  bool bound_ = false;
  int port_ = 0;
  std::string host_;
  std::map<std::string, std::string> files_;  // web root: name -> contents

  std::mutex intro_mutex_;  // guards the intro messages and new_skeletons_
  std::string info_message_, cameras_message_;
  std::map<std::string, std::string> skeleton_messages_;
  std::vector<pb::SkeletonDef> new_skeletons_;  // for the encoder, taken on the viewer thread

  std::mutex frame_mutex_;       // guards changes_, pending_, have_pending_, posted_
  std::vector<Change> changes_;  // in the order they came; before pending_
  pb::Frame pending_;
  bool have_pending_ = false, posted_ = false;

  // The viewer's thread only.
  std::set<connection_hdl, std::owner_less<connection_hdl>> clients_;
  bool stopping_ = false;
  pb::Frame working_;
  std::vector<Change> working_changes_;
  ViewerFrameEncoder encoder_;
  std::string frame_text_, status_message_;
  std::unique_ptr<asio::steady_timer> status_timer_;

  std::atomic<size_t> clients_count_{0};
  int64_t last_taken_ns_ = -1;  // capture time of the last frame taken (under frame_mutex_)
  std::atomic<uint64_t> over_rate_{0};
  std::atomic<uint64_t> sent_{0}, dropped_{0}, refused_{0}, malformed_{0}, http_requests_{0},
      bad_requests_{0};
};

ViewerServer::ViewerServer(const ViewerConfig& config, std::function<pb::Status()> status)
    : impl_(std::make_unique<Impl>(config, std::move(status))) {}
ViewerServer::~ViewerServer() { Stop(); }
void ViewerServer::SetInfo(const pb::ServerInfo& info) { impl_->SetInfo(info); }
void ViewerServer::SetSkeleton(const pb::SkeletonDef& def) { impl_->SetSkeleton(def); }
void ViewerServer::SetCameras(const Rig& rig, const Eigen::Quaterniond& wire_from_world) {
  impl_->SetCameras(rig, wire_from_world);
}
void ViewerServer::Bind() { impl_->Bind(); }
int ViewerServer::port() const { return impl_->port(); }
std::string ViewerServer::url() const { return impl_->url(); }
void ViewerServer::Start() { impl_->Start(); }
void ViewerServer::Stop() { impl_->Stop(); }
void ViewerServer::OnFrame(const pb::Frame& frame) { impl_->OnFrame(frame); }
void ViewerServer::OnSkeleton(const pb::SkeletonDef& def) { impl_->OnChange(def); }
void ViewerServer::OnSubjectEvent(const pb::SubjectEvent& event) { impl_->OnChange(event); }
void ViewerServer::OnInfo(const pb::ServerInfo& info) { impl_->OnChange(info); }
ViewerCounters ViewerServer::counters() const { return impl_->counters(); }

}  // namespace mocap
