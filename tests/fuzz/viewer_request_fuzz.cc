// What a viewer client sends: WebSocket text messages and HTTP resources. Refusals are fine;
// crashes, hangs and sanitizer reports are not. A message that parses must be one the server
// knows.
#include <cstddef>
#include <cstdint>
#include <cstdlib>
#include <string>
#include <string_view>

#include "service/output/viewer/viewer_request.h"

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
  const std::string_view text(reinterpret_cast<const char*>(data), size);
  std::string error;
  const std::optional<mocap::ViewerRequest> request = mocap::ParseViewerMessage(text, &error);
  if (!request && error.empty()) std::abort();
  if (request && request->kind != mocap::ViewerRequest::Kind::kHello &&
      request->kind != mocap::ViewerRequest::Kind::kPing)
    std::abort();
  const std::optional<std::string> file = mocap::RequestedFile(text);
  // Never anything that leaves the web root.
  if (file && (file->empty() || file->find('/') != std::string::npos || (*file)[0] == '.'))
    std::abort();
  mocap::ContentTypeOf(text);
  return 0;
}
