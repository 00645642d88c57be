find_package(CLI11 REQUIRED)
find_package(cppzmq REQUIRED)
find_package(nlohmann_json 3 REQUIRED)

# Detector keypoints over ZeroMQ: subscribing one topic per camera, publishing (mocap synth).
mocap_add_library(mocap_kp2d_zmq
  SOURCES kp2d_zmq.cc
  PUBLIC_LINKS mocap_capture cppzmq)

# The `mocap` command line: one file of subcommands per area, registered in main.cc.
mocap_add_executable(mocap
  SOURCES
    cli/main.cc
    cli/bvh_commands.cc
    cli/calib_commands.cc
    cli/denoise_commands.cc
    cli/ik_commands.cc
    cli/progress.cc
    cli/session_commands.cc
    cli/synth_commands.cc
  LINKS mocap_ik mocap_capture mocap_kp2d_zmq mocap_denoise CLI11::CLI11
        nlohmann_json::nlohmann_json)
target_compile_definitions(mocap PRIVATE MOCAP_VERSION="${PROJECT_VERSION}")
# MOCAP_DATA_DIR, MOCAP_MODELS_DIR: the bundled clips, keypoint maps, default model and filters.
mocap_add_data_paths(mocap)
