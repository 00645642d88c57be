# The viewer's parsing of what clients send, on its own: mocap_service links it, and the fuzz
# build (tests/fuzz) adds this folder alone.
find_package(nlohmann_json 3 REQUIRED)
mocap_add_library(mocap_viewer_request
  SOURCES viewer_request.cc
  PRIVATE_LINKS nlohmann_json::nlohmann_json)
