#include "service/data_paths.h"

#include <cstdlib>
#include <filesystem>

namespace mocap {
namespace {

std::string Locate(const char* env, const char* build_tree, const char* installed) {
  if (const char* value = std::getenv(env); value != nullptr && *value != '\0') return value;
  std::error_code ec;
  if (std::filesystem::is_directory(build_tree, ec)) return build_tree;
  return installed;
}

}  // namespace

std::string BundledDataDir() {
  return Locate("MOCAPD_DATA_DIR", MOCAP_SOURCE_DATA_DIR, MOCAP_INSTALL_DATA_DIR);
}

std::string BundledModelsDir() {
  return Locate("MOCAPD_MODELS_DIR", MOCAP_SOURCE_MODELS_DIR, MOCAP_INSTALL_MODELS_DIR);
}

std::string BundledWebDir() {
  return Locate("MOCAPD_WEB_DIR", MOCAP_SOURCE_WEB_DIR, MOCAP_INSTALL_WEB_DIR);
}

}  // namespace mocap
