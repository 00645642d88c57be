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

TEST(Logging, UnwritableFileNamesTheField) {
  LoggingConfig config;
  config.file = "/proc/no/such/dir/mocapd.log";
  EXPECT_THROW(SetUpLogging(config), InputError);
}

TEST(JsonQuote, EscapesControlCharacters) {
  EXPECT_EQ(JsonQuote("a\"b\\c"), "\"a\\\"b\\\\c\"");
  EXPECT_EQ(JsonQuote(std::string("\x01", 1)), "\"\\u0001\"");
}

}  // namespace
}  // namespace mocap
