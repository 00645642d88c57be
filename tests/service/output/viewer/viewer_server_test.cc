// The viewer's server over real sockets: HTTP from the web root, the WebSocket handshake, and
// what a stalled, a surplus or a misbehaving client gets. The client side is raw TCP (the
// browser test, tests/browser, drives it with a real browser).
#include "service/output/viewer/viewer_server.h"

#include <arpa/inet.h>
#include <gtest/gtest.h>

#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>
#include <random>

#include <chrono>
#include <fstream>
#include <string>

#include <nlohmann/json.hpp>

#include "ik/input_error.h"
#include "tests/service/output/subject_frames.h"
#include "tests/service/test_util.h"

namespace mocap {
namespace {

class Socket {
 public:
  explicit Socket(int port) : fd_(socket(AF_INET, SOCK_STREAM, 0)) {
    sockaddr_in address{};
    address.sin_family = AF_INET;
    address.sin_port = htons(static_cast<uint16_t>(port));
    address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    connected_ = connect(fd_, reinterpret_cast<sockaddr*>(&address), sizeof(address)) == 0;
    timeval timeout{5, 0};
    setsockopt(fd_, SOL_SOCKET, SO_RCVTIMEO, &timeout, sizeof(timeout));
  }
  ~Socket() { close(fd_); }
  bool connected() const { return connected_; }
  void Send(const std::string& bytes) {
    ASSERT_EQ(send(fd_, bytes.data(), bytes.size(), MSG_NOSIGNAL),
              static_cast<ssize_t>(bytes.size()));
  }
  // Reads until the end of the HTTP head (and `body_bytes` more), the peer closes, or 5 s pass.
  std::string ReadResponse() {
    std::string reply;
    char buffer[4096];
    for (;;) {
      const ssize_t n = recv(fd_, buffer, sizeof(buffer), 0);
      if (n <= 0) break;
      reply.append(buffer, static_cast<size_t>(n));
      const size_t head = reply.find("\r\n\r\n");
      if (head == std::string::npos) continue;
      const size_t length = reply.find("Content-Length: ");
      if (length == std::string::npos || length > head) break;
      if (reply.size() >= head + 4 + std::stoul(reply.substr(length + 16))) break;
    }
    return reply;
  }
  // Whatever arrives next ("" when the peer closes or 5 s pass).
  std::string ReadSome() {
    char buffer[65536];
    const ssize_t n = recv(fd_, buffer, sizeof(buffer), 0);
    return n > 0 ? std::string(buffer, static_cast<size_t>(n)) : std::string();
  }

 private:
  int fd_;
  bool connected_ = false;
};

const char kUpgrade[] =
    "GET /ws HTTP/1.1\r\nHost: 127.0.0.1\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n"
    "Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n\r\n";

// One client -> server WebSocket text message (masked, as RFC 6455 requires of clients).
std::string MaskedTextFrame(const std::string& payload) {
  std::string frame = {static_cast<char>(0x81), static_cast<char>(0x80 | payload.size())};
  const char mask[4] = {1, 2, 3, 4};
  frame.append(mask, 4);
  for (size_t i = 0; i < payload.size(); ++i) frame.push_back(payload[i] ^ mask[i % 4]);
  return frame;
}

// Server -> client WebSocket messages (unmasked text frames) from a connected socket; starts
// with what followed the handshake's reply.
class WsReader {
 public:
  WsReader(Socket& socket, const std::string& handshake_reply) : socket_(socket) {
    const size_t head = handshake_reply.find("\r\n\r\n");
    if (head != std::string::npos) buffer_ = handshake_reply.substr(head + 4);
  }
  // The next message's JSON, skipping "status" messages; null when none comes within 5 s.
  nlohmann::json Next() {
    const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(5);
    while (std::chrono::steady_clock::now() < deadline) {
      std::string text;
      if (!Frame(&text)) return nullptr;
      nlohmann::json message = nlohmann::json::parse(text, nullptr, false);
      if (message.is_object() && message.value("type", "") == "status") continue;
      return message;
    }
    return nullptr;
  }

 private:
  bool Frame(std::string* text) {
    for (;;) {
      if (buffer_.size() >= 2) {
        size_t length = static_cast<uint8_t>(buffer_[1]) & 0x7f, at = 2;
        if (length == 126 && buffer_.size() >= 4) {
          length = (static_cast<uint8_t>(buffer_[2]) << 8) | static_cast<uint8_t>(buffer_[3]);
          at = 4;
        } else if (length == 127 && buffer_.size() >= 10) {
          length = 0;
          for (int i = 2; i < 10; ++i) length = (length << 8) | static_cast<uint8_t>(buffer_[i]);
          at = 10;
        }
        if (length < 126 || at > 2) {
          if (buffer_.size() >= at + length) {
            *text = buffer_.substr(at, length);
            buffer_.erase(0, at + length);
            return true;
          }
        }
      }
      const std::string more = socket_.ReadSome();
      if (more.empty()) return false;
      buffer_ += more;
    }
  }

  Socket& socket_;
  std::string buffer_;
};

class ViewerServerTest : public ::testing::Test {
 protected:
  void SetUp() override {
    const std::string dir = test::TempDir("viewer_web");
    std::ofstream(dir + "/index.html") << "<p>mocapd</p>";
    std::ofstream(dir + "/viewer.js") << "console.log(1);";
    config_.listen = "127.0.0.1:0";
    config_.web_root = dir;
    config_.max_clients = 2;
  }
  std::unique_ptr<ViewerServer> StartServer() {
    auto server = std::make_unique<ViewerServer>(config_, [] { return pb::Status(); });
    server->Bind();
    server->Start();
    return server;
  }
  // A frame of 300 joints (about 12 KB of JSON).
  static pb::Frame BigFrame(uint64_t sequence) {
    pb::Frame frame;
    frame.set_sequence(sequence);
    pb::SubjectPose* pose = frame.add_subjects();
    pose->set_subject("actor");
    for (int j = 0; j < 300; ++j) {
      pb::Quat* q = pose->add_local_rotations();
      q->set_x(0.123456);
      q->set_w(0.987654);
      pose->add_joint_confidence(0.9f);
    }
    return frame;
  }
  ViewerConfig config_;
};

TEST_F(ViewerServerTest, ServesTheWebRootAndRefusesEverythingElse) {
  auto server = StartServer();
  ASSERT_GT(server->port(), 0);
  {
    Socket s(server->port());
    s.Send("GET / HTTP/1.1\r\nHost: x\r\n\r\n");
    const std::string reply = s.ReadResponse();
    EXPECT_EQ(reply.rfind("HTTP/1.1 200", 0), 0u) << reply;
    EXPECT_NE(reply.find("text/html"), std::string::npos) << reply;
    EXPECT_NE(reply.find("<p>mocapd</p>"), std::string::npos) << reply;
  }
  for (const char* request : {"GET /../index.html HTTP/1.1\r\nHost: x\r\n\r\n",
                              "GET /missing.js HTTP/1.1\r\nHost: x\r\n\r\n",
                              "POST / HTTP/1.1\r\nHost: x\r\nContent-Length: 0\r\n\r\n",
                              "\x01\x02garbage that is no HTTP\r\n\r\n"}) {
    Socket s(server->port());
    s.Send(request);
    const std::string reply = s.ReadResponse();
    EXPECT_EQ(reply.rfind("HTTP/1.1 4", 0), 0u) << request << " -> " << reply;
  }
  ASSERT_TRUE(test::WaitFor([&] { return server->counters().bad_requests == 4; }))
      << server->counters().bad_requests;
  // Still serving.
  Socket s(server->port());
  s.Send("GET /viewer.js HTTP/1.1\r\nHost: x\r\n\r\n");
  EXPECT_NE(s.ReadResponse().find("console.log(1);"), std::string::npos);
}

TEST_F(ViewerServerTest, BindNamesTheFieldWhenThePortIsTaken) {
  auto first = StartServer();
  config_.listen = "127.0.0.1:" + std::to_string(first->port());
  ViewerServer second(config_, nullptr);
  try {
    second.Bind();
    FAIL() << "bound a port in use";
  } catch (const InputError& e) {
    EXPECT_NE(std::string(e.what()).find("viewer.listen"), std::string::npos) << e.what();
  }
}

TEST_F(ViewerServerTest, AWebRootWithoutIndexIsRefused) {
  config_.web_root = test::TempDir("viewer_empty_web");
  ViewerServer server(config_, nullptr);
  EXPECT_THROW(server.Bind(), InputError);
}

TEST_F(ViewerServerTest, ClientsBeyondMaxClientsAreRefusedAndCounted) {
  auto server = StartServer();
  Socket a(server->port()), b(server->port()), c(server->port());
  a.Send(kUpgrade);
  EXPECT_EQ(a.ReadResponse().rfind("HTTP/1.1 101", 0), 0u);
  b.Send(kUpgrade);
  EXPECT_EQ(b.ReadResponse().rfind("HTTP/1.1 101", 0), 0u);
  c.Send(kUpgrade);
  EXPECT_EQ(c.ReadResponse().rfind("HTTP/1.1 503", 0), 0u);
  EXPECT_TRUE(test::WaitFor([&] { return server->counters().refused_connections == 1; }));
  EXPECT_EQ(server->counters().clients, 2u);
  EXPECT_EQ(server->counters().bad_requests, 0u);  // a refusal is not a bad request
}

TEST_F(ViewerServerTest, MalformedMessagesAreCountedAndTheClientStaysConnected) {
  auto server = StartServer();
  Socket a(server->port());
  a.Send(kUpgrade);
  ASSERT_EQ(a.ReadResponse().rfind("HTTP/1.1 101", 0), 0u);
  a.Send(MaskedTextFrame("not json"));
  a.Send(MaskedTextFrame(R"({"type":"shutdown"})"));
  EXPECT_TRUE(test::WaitFor([&] { return server->counters().malformed_messages == 2; }));
  EXPECT_EQ(server->counters().clients, 1u);
}

TEST_F(ViewerServerTest, AStalledClientMissesFramesAndNeverBlocksThePublisher) {
  config_.max_fps = 0;  // every frame (they all carry the same capture time)
  auto server = StartServer();
  Socket stalled(server->port());  // handshakes, then never reads again
  stalled.Send(kUpgrade);
  ASSERT_EQ(stalled.ReadResponse().rfind("HTTP/1.1 101", 0), 0u);
  ASSERT_TRUE(test::WaitFor([&] { return server->counters().clients == 1; }));
  // Far more than the socket buffers hold (36 MB), paced so that the viewer's thread takes
  // each one: every OnFrame returns at once, and the frames the client cannot take are dropped,
  // not queued.
  const pb::Frame frame = BigFrame(1);
  const int kFrames = 3000;
  for (int i = 0; i < kFrames; ++i) {
    server->OnFrame(frame);
    std::this_thread::sleep_for(std::chrono::microseconds(200));
  }
  ASSERT_TRUE(test::WaitFor([&] {
    const ViewerCounters c = server->counters();
    return c.frames_sent + c.frames_dropped == kFrames;
  })) << server->counters().frames_sent
      << " + " << server->counters().frames_dropped;
  EXPECT_GT(server->counters().frames_dropped, kFrames / 2);
  EXPECT_GT(server->counters().frames_sent, 0u);
}

TEST_F(ViewerServerTest, AStreamAboveMaxFpsSendsEveryOtherFrameAndOneAtTheCapEveryFrame) {
  for (const double stream_fps : {120.0, 60.0}) {
    config_.max_fps = 60;
    auto server = StartServer();
    Socket client(server->port());
    client.Send(kUpgrade);
    ASSERT_EQ(client.ReadResponse().rfind("HTTP/1.1 101", 0), 0u);
    ASSERT_TRUE(test::WaitFor([&] { return server->counters().clients == 1; }));
    const int kFrames = 120;
    std::mt19937 rng(7);
    std::uniform_real_distribution<double> jitter_ms(-1.0, 1.0);
    for (int i = 0; i < kFrames; ++i) {
      pb::Frame frame = BigFrame(i + 1);
      frame.set_capture_time_ns(
          static_cast<int64_t>((1e3 * i / stream_fps + 5.0 + jitter_ms(rng)) * 1e6));
      server->OnFrame(frame);
      // Each frame is sent, missed or over the rate before the next one comes.
      ASSERT_TRUE(test::WaitFor([&] {
        const ViewerCounters c = server->counters();
        return c.frames_sent + c.frames_dropped + c.frames_over_rate ==
               static_cast<uint64_t>(i + 1);
      }));
    }
    const ViewerCounters c = server->counters();
    if (stream_fps > 60) {
      EXPECT_NEAR(static_cast<double>(c.frames_over_rate), kFrames / 2, 2) << stream_fps;
    } else {
      EXPECT_EQ(c.frames_over_rate, 0u) << stream_fps;
    }
  }
}

std::string Summary(const nlohmann::json& m) {
  if (!m.is_object()) return "(none)";
  const std::string type = m.value("type", "");
  if (type == "skeleton") return "skeleton " + m.value("subject", "");
  if (type == "subject") return m.value("event", "") + " " + m.value("subject", "");
  if (type == "info") {
    std::string text = "info";
    for (const auto& s : m["subjects"]) text += " " + s.get<std::string>();
    return text;
  }
  if (type == "frame") {
    std::string text = "frame " + std::to_string(m.value("sequence", 0));
    for (const auto& s : m["subjects"])
      text += " " + s.value("name", "") + (s["positions_m"].empty() ? "(no positions)" : "");
    return text;
  }
  return type;
}

// What the publisher's tap passes on: a connected client sees each subject's skeleton before
// its first frame and its loss after its last one, in order (a frame still waiting goes first);
// a client that connects later is introduced to the subjects tracked now only.
TEST_F(ViewerServerTest, SubjectsThatComeAndGoReachEveryClientInOrder) {
  config_.max_fps = 0;
  auto server = StartServer();
  Socket a(server->port());
  a.Send(kUpgrade);
  const std::string reply = a.ReadResponse();
  ASSERT_EQ(reply.rfind("HTTP/1.1 101", 0), 0u);
  ASSERT_TRUE(test::WaitFor([&] { return server->counters().clients == 1; }));
  WsReader reader(a, reply);

  pb::ServerInfo info = test::TestServerInfo(5);
  server->OnSkeleton(test::SubjectDef("subject_1"));
  server->OnSubjectEvent(test::SubjectEventOf("subject_1", pb::SubjectEvent::APPEARED, 1001));
  info.add_subjects("subject_1");
  server->OnInfo(info);
  server->OnFrame(test::OutputFrameWith(1, 5, {"subject_1"})->frame);
  server->OnSkeleton(test::SubjectDef("subject_2"));
  server->OnSubjectEvent(test::SubjectEventOf("subject_2", pb::SubjectEvent::APPEARED, 1002));
  info.add_subjects("subject_2");
  server->OnInfo(info);
  server->OnFrame(test::OutputFrameWith(2, 5, {"subject_1", "subject_2"})->frame);
  server->OnSubjectEvent(test::SubjectEventOf("subject_1", pb::SubjectEvent::LOST, 1002));
  info.clear_subjects();
  info.add_subjects("subject_2");
  server->OnInfo(info);
  server->OnFrame(test::OutputFrameWith(3, 5, {"subject_2", "subject_1"})->frame);

  std::vector<std::string> got;
  for (int i = 0; i < 11; ++i) got.push_back(Summary(reader.Next()));
  // The last frame still names subject_1 (a processor's bug, say): it goes out without positions.
  EXPECT_EQ(got, (std::vector<std::string>{
                     "skeleton subject_1", "appeared subject_1", "info subject_1",
                     "frame 1 subject_1", "skeleton subject_2", "appeared subject_2",
                     "info subject_1 subject_2", "frame 2 subject_1 subject_2", "lost subject_1",
                     "info subject_2", "frame 3 subject_2 subject_1(no positions)"}));

  Socket b(server->port());
  b.Send(kUpgrade);
  const std::string reply_b = b.ReadResponse();
  ASSERT_EQ(reply_b.rfind("HTTP/1.1 101", 0), 0u);
  WsReader later(b, reply_b);
  EXPECT_EQ(Summary(later.Next()), "info subject_2");
  EXPECT_EQ(Summary(later.Next()), "skeleton subject_2");
}

TEST_F(ViewerServerTest, WithoutClientsFramesCostNothingAndCountNothing) {
  auto server = StartServer();
  for (int i = 0; i < 100; ++i) server->OnFrame(BigFrame(i));
  const ViewerCounters c = server->counters();
  EXPECT_EQ(c.frames_sent + c.frames_dropped, 0u);
}

}  // namespace
}  // namespace mocap
