#include "service/output/viewer/viewer_request.h"

#include <nlohmann/json.hpp>

namespace mocap {

std::optional<ViewerRequest> ParseViewerMessage(std::string_view text, std::string* error) {
  if (text.size() > kMaxViewerMessageBytes) {
    *error = "message longer than " + std::to_string(kMaxViewerMessageBytes) + " bytes";
    return std::nullopt;
  }
  const nlohmann::json message =
      nlohmann::json::parse(text.begin(), text.end(), nullptr, /*allow_exceptions=*/false);
  if (message.is_discarded()) {
    *error = "not JSON";
    return std::nullopt;
  }
  if (!message.is_object()) {
    *error = "not a JSON object";
    return std::nullopt;
  }
  const auto type = message.find("type");
  if (type == message.end() || !type->is_string()) {
    *error = "no \"type\" string";
    return std::nullopt;
  }
  ViewerRequest request;
  const std::string& name = type->get_ref<const std::string&>();
  if (name == "hello") {
    request.kind = ViewerRequest::Kind::kHello;
  } else if (name == "ping") {
    request.kind = ViewerRequest::Kind::kPing;
    const auto id = message.find("id");
    if (id != message.end()) {
      if (!id->is_number_integer()) {
        *error = "\"id\" is not an integer";
        return std::nullopt;
      }
      request.id = id->is_number_unsigned() && id->get<uint64_t>() > INT64_MAX ? INT64_MAX
                                                                               : id->get<int64_t>();
    }
  } else {
    *error = "unknown type '" + name.substr(0, 32) + "'";
    return std::nullopt;
  }
  return request;
}

std::optional<std::string> RequestedFile(std::string_view resource) {
  if (resource.size() > 128 || resource.empty() || resource[0] != '/') return std::nullopt;
  resource.remove_prefix(1);
  const size_t query = resource.find('?');
  if (query != std::string_view::npos) resource = resource.substr(0, query);
  if (resource.empty()) return std::string("index.html");
  if (resource[0] == '.') return std::nullopt;  // hidden files, "." and ".."
  for (const char c : resource) {
    const bool ok = (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z') || (c >= '0' && c <= '9') ||
                    c == '.' || c == '_' || c == '-';
    if (!ok) return std::nullopt;  // '/', '%', '\\', spaces, control bytes...
  }
  return std::string(resource);
}

const char* ContentTypeOf(std::string_view file) {
  auto ends_with = [&](std::string_view suffix) {
    return file.size() >= suffix.size() && file.substr(file.size() - suffix.size()) == suffix;
  };
  if (ends_with(".html")) return "text/html; charset=utf-8";
  if (ends_with(".js") || ends_with(".mjs")) return "text/javascript; charset=utf-8";
  if (ends_with(".css")) return "text/css; charset=utf-8";
  if (ends_with(".json")) return "application/json";
  if (ends_with(".png")) return "image/png";
  if (ends_with(".txt") || ends_with("LICENSE")) return "text/plain; charset=utf-8";
  return "application/octet-stream";
}

}  // namespace mocap
