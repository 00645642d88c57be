#include "service/logging.h"

#include <gtest/gtest.h>
#include <spdlog/spdlog.h>

#include <fstream>
#include <nlohmann/json.hpp>

#include "ik/input_error.h"
#include "tests/service/test_util.h"

namespace mocap {
namespace {

TEST(Logging, JsonLinesAreValidJsonWithTheMessageEscaped) {
  LoggingConfig config;
  config.json = true;
  config.level = "info";
  config.file = test::TempDir("logging") + "/mocapd.log";
  SetUpLogging(config, "mocapd-test");
  spdlog::info("a \"quoted\" message\twith a tab and a newline\n");
  spdlog::debug("below the level: not written");
  spdlog::warn("second");
  spdlog::default_logger()->flush();
  std::ifstream in(config.file);
  std::string line;
  std::vector<nlohmann::json> lines;
  while (std::getline(in, line)) lines.push_back(nlohmann::json::parse(line));
  ASSERT_EQ(lines.size(), 2u);
  EXPECT_EQ(lines[0]["msg"], "a \"quoted\" message\twith a tab and a newline\n");
  EXPECT_EQ(lines[0]["level"], "info");
  EXPECT_EQ(lines[0]["logger"], "mocapd-test");
  EXPECT_EQ(lines[1]["level"], "warning");
  EXPECT_NE(lines[0]["time"].get<std::string>().find('T'), std::string::npos);
  spdlog::set_default_logger(std::make_shared<spdlog::logger>("quiet"));
}

// A message carrying bytes that are not UTF-8 (a file name in Latin-1, a peer's bytes) still
// makes a line that JSON parsers accept: the bytes become U+FFFD.
TEST(Logging, JsonLinesStayValidForMessagesThatAreNotUtf8) {
  LoggingConfig config;
  config.json = true;
  config.level = "info";
  config.file = test::TempDir("logging_utf8") + "/mocapd.log";
  SetUpLogging(config, "mocapd-test");
  spdlog::info("{}", std::string("caf\xe9 \xff\xfe and \xc3\xa9"));
  spdlog::default_logger()->flush();
  std::ifstream in(config.file);
  std::string line;
  ASSERT_TRUE(std::getline(in, line));
  ASSERT_TRUE(nlohmann::json::accept(line)) << line;
  EXPECT_EQ(nlohmann::json::parse(line)["msg"], "caf\uFFFD \uFFFD\uFFFD and \u00e9");
  spdlog::set_default_logger(std::make_shared<spdlog::logger>("quiet"));
}

TEST(Logging, UnwritableFileNamesTheField) {
  LoggingConfig config;
  config.file = "/proc/no/such/dir/mocapd.log";
  try {
    SetUpLogging(config);
    FAIL() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(e.source(), config.file);
    EXPECT_NE(std::string(e.what()).find("field 'logging.file'"), std::string::npos) << e.what();
  }
}

TEST(JsonQuote, EscapesControlCharacters) {
  EXPECT_EQ(JsonQuote("a\"b\\c"), "\"a\\\"b\\\\c\"");
  EXPECT_EQ(JsonQuote(std::string("\x01", 1)), "\"\\u0001\"");
  EXPECT_EQ(JsonQuote("\xc3\xa9"), "\"\xc3\xa9\"");  // UTF-8 passes as it is
  EXPECT_EQ(JsonQuote("a\xe9"), "\"a\xef\xbf\xbd\"");  // a stray byte: U+FFFD
}

}  // namespace
}  // namespace mocap
