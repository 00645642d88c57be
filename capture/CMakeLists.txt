# capture: cameras, calibration files, 2D keypoint input, frame assembly, triangulation,
# synthetic rig, session files. Session files: docs/session-format.md.
include(MocapOpenCV)
find_package(tomlplusplus REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(ZLIB REQUIRED)

mocap_add_library(mocap_capture
  SOURCES
    assignment.cc
    calibration.cc
    camera.cc
    crc32.cc
    frame_assembler.cc
    keypoint_message.cc
    openpose_json.cc
    people_tracker.cc
    reprojection.cc
    session.cc
    synthetic_rig.cc
    triangulation.cc
  PUBLIC_LINKS mocap_ik mocap_proto
  PRIVATE_LINKS mocap::opencv tomlplusplus::tomlplusplus nlohmann_json::nlohmann_json ZLIB::ZLIB)
