#include "service/output/viewer/viewer_request.h"

#include <gtest/gtest.h>

namespace mocap {
namespace {

TEST(ParseViewerMessage, ReadsHelloAndPing) {
  std::string error;
  auto hello = ParseViewerMessage(R"({"type":"hello"})", &error);
  ASSERT_TRUE(hello) << error;
  EXPECT_EQ(hello->kind, ViewerRequest::Kind::kHello);
  auto ping = ParseViewerMessage(R"({"type":"ping","id":42,"extra":[1,2]})", &error);
  ASSERT_TRUE(ping) << error;
  EXPECT_EQ(ping->kind, ViewerRequest::Kind::kPing);
  EXPECT_EQ(ping->id, 42);
}

TEST(ParseViewerMessage, RefusesWhatIsNotAMessage) {
  for (const char* text :
       {"", "not json", "[1,2]", "\"hello\"", "{}", R"({"type":3})", R"({"type":"launch"})",
        R"({"type":"ping","id":"x"})", R"({"type":"ping","id":1.5})", "{\"type\":\"hello\""}) {
    std::string error;
    EXPECT_FALSE(ParseViewerMessage(text, &error)) << text;
    EXPECT_FALSE(error.empty()) << text;
  }
  std::string error;
  const std::string huge = R"({"type":"hello","pad":")" + std::string(5000, 'x') + "\"}";
  EXPECT_FALSE(ParseViewerMessage(huge, &error));
  EXPECT_NE(error.find("longer"), std::string::npos) << error;
}

TEST(RequestedFile, MapsTheRootAndPlainNamesOnly) {
  EXPECT_EQ(RequestedFile("/").value_or(""), "index.html");
  EXPECT_EQ(RequestedFile("/?x=1").value_or(""), "index.html");
  EXPECT_EQ(RequestedFile("/viewer.js?v=2").value_or(""), "viewer.js");
  EXPECT_EQ(RequestedFile("/three.module.js").value_or(""), "three.module.js");
  for (const char* bad : {"", "index.html", "/../etc/passwd", "/..", "/.hidden", "/a/b.js",
                          "/%2e%2e/x", "/a\\b", "/a b", "/a\nb"})
    EXPECT_FALSE(RequestedFile(bad)) << bad;
  EXPECT_FALSE(RequestedFile("/" + std::string(200, 'a')));
}

TEST(ContentTypeOf, ByExtension) {
  EXPECT_STREQ(ContentTypeOf("index.html"), "text/html; charset=utf-8");
  EXPECT_STREQ(ContentTypeOf("three.module.js"), "text/javascript; charset=utf-8");
  EXPECT_STREQ(ContentTypeOf("blob"), "application/octet-stream");
}

}  // namespace
}  // namespace mocap
