// Paths of the committed test fixtures.
#pragma once

#include <string>

namespace mocap::test {

inline std::string DataPath(const std::string& relative) {
  return std::string(MOCAP_TEST_DATA_DIR) + "/" + relative;
}

// A path relative to the source tree's root.
inline std::string SourcePath(const std::string& relative) {
  return std::string(MOCAP_TEST_DATA_DIR) + "/../../" + relative;
}

inline std::string ShippedDataPath(const std::string& relative) {
  return std::string(MOCAP_DATA_DIR) + "/" + relative;
}

}  // namespace mocap::test
