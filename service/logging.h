// spdlog set-up for mocapd: one default logger writing to stderr (and optionally a file),
// as text or as JSON lines ({"time": ..., "level": ..., "logger": ..., "msg": ...}).
#pragma once

#include <string>

#include "service/config.h"

namespace mocap {

// Replaces spdlog's default logger. Throws InputError naming logging.file when it cannot be opened.
void SetUpLogging(const LoggingConfig& config, const std::string& name = "mocapd");

// `text` as a JSON string literal (quotes included); bytes that are not UTF-8 become U+FFFD.
std::string JsonQuote(const std::string& text);

}  // namespace mocap
