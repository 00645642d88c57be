// Where the data that ships with mocapd (demo clips, keypoint maps, models, the viewer's page)
// is found:
// $MOCAPD_DATA_DIR / $MOCAPD_MODELS_DIR when set, else the source tree it was built from
// when that still exists, else the install prefix (share/mocapd/data, share/mocapd/models).
#pragma once

#include <string>

namespace mocap {

std::string BundledDataDir();
std::string BundledModelsDir();
// The viewer's page and scripts ($MOCAPD_WEB_DIR, service/clients/web, share/mocapd/web).
std::string BundledWebDir();

}  // namespace mocap
