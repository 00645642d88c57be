// Where the data that ships with mocapd (demo clips, keypoint maps, models) is found:
// $MOCAPD_DATA_DIR / $MOCAPD_MODELS_DIR when set, else the source tree it was built from
// when that still exists, else the install prefix (share/mocapd/data, share/mocapd/models).
#pragma once

#include <string>

namespace mocap {

std::string BundledDataDir();
std::string BundledModelsDir();

}  // namespace mocap
