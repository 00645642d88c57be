// What a viewer client sends, parsed without trusting it: the WebSocket's text messages and
// the HTTP request's resource. No network code here (the fuzzers link this alone).
#pragma once

#include <cstddef>
#include <cstdint>
#include <optional>
#include <string>
#include <string_view>

namespace mocap {

// Client messages longer than this are refused (the server closes the connection).
constexpr size_t kMaxViewerMessageBytes = 4096;

// One client message (docs/protocol.md, "Viewer WebSocket"): a JSON object whose "type" is
//   "hello"  -> the server sends info, skeletons and cameras again
//   "ping"   -> the server answers {"type":"pong","id":ID,"server_time_ns":...}
struct ViewerRequest {
  enum class Kind { kHello, kPing };
  Kind kind = Kind::kHello;
  int64_t id = 0;  // ping: echoed in the pong (an integer, 0 when absent)
};

// nullopt and *error (why) when `text` is not such a message: not JSON, not an object, no or
// an unknown "type", a non-integer "id", longer than kMaxViewerMessageBytes.
std::optional<ViewerRequest> ParseViewerMessage(std::string_view text, std::string* error);

// The file of the web root an HTTP GET of `resource` names: "/" -> "index.html",
// "/viewer.js?v=2" -> "viewer.js". nullopt for anything else: no leading '/', a sub-folder,
// "..", a hidden file, percent-escapes, characters outside [A-Za-z0-9._-], over 128 bytes.
std::optional<std::string> RequestedFile(std::string_view resource);

// The Content-Type to serve `file` with (by extension; application/octet-stream otherwise).
const char* ContentTypeOf(std::string_view file);

}  // namespace mocap
