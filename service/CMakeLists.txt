find_package(CLI11 REQUIRED)
find_package(cppzmq REQUIRED)
find_package(nlohmann_json 3 REQUIRED)
find_package(spdlog REQUIRED)
find_package(yaml-cpp REQUIRED)

include(GNUInstallDirs)
set(MOCAP_INSTALL_SHARE "${CMAKE_INSTALL_FULL_DATADIR}/mocapd")

# The viewer's parsing of client input (also fuzzed, so built before the fuzz build stops).
add_subdirectory(output/viewer)

# Detector keypoints over ZeroMQ: subscribing one topic per camera, publishing (mocap synth).
mocap_add_library(mocap_kp2d_zmq
  SOURCES sources/kp2d_zmq.cc
  PUBLIC_LINKS mocap_capture cppzmq)

# mocap_client: what a C++ subscriber needs (wire framing, the client, coordinate helpers).
mocap_add_library(mocap_client
  SOURCES
    clients/cpp/client.cc
    clients/cpp/coordinates.cc
    clients/cpp/curve_keys.cc
    clients/cpp/wire.cc
  PUBLIC_LINKS mocap_proto mocap_ik cppzmq)

set(MOCAP_SERVICE_DEFINITIONS
  MOCAP_VERSION="${PROJECT_VERSION}"
  MOCAP_SOURCE_DATA_DIR="${MOCAP_DATA_DIR}"
  MOCAP_SOURCE_MODELS_DIR="${MOCAP_MODELS_DIR}"
  MOCAP_INSTALL_DATA_DIR="${MOCAP_INSTALL_SHARE}/data"
  MOCAP_INSTALL_MODELS_DIR="${MOCAP_INSTALL_SHARE}/models"
  MOCAP_SOURCE_WEB_DIR="${CMAKE_CURRENT_SOURCE_DIR}/clients/web"
  MOCAP_INSTALL_WEB_DIR="${MOCAP_INSTALL_SHARE}/web")

# mocap_input: the config and the daemon's input (the sources and what they load, built by
# BuildInput), without the processing stages: no libtorch, so the fuzz build has it too.
mocap_add_library(mocap_input
  SOURCES
    config.cc
    config_reader.cc
    data_paths.cc
    input_setup.cc
    sources/openpose_source.cc
    sources/replay_source.cc
    sources/source.cc
    sources/synthetic_source.cc
    sources/zmq_source.cc
    pipeline/stats.cc
    output/notifier.cc
    output/recorder.cc
  PUBLIC_LINKS mocap_kp2d_zmq mocap_capture mocap_ik mocap_proto cppzmq spdlog::spdlog
               Threads::Threads
  PRIVATE_LINKS yaml-cpp)
target_compile_definitions(mocap_input PRIVATE ${MOCAP_SERVICE_DEFINITIONS})
if(MOCAP_FUZZ)
  return()  # the rest needs libtorch
endif()

# mocap_service: the daemon's parts, linked by mocapd, the mocap CLI and the tests.
mocap_add_library(mocap_service
  SOURCES
    daemon.cc
    logging.cc
    pipeline/ik_stage.cc
    pipeline/pose_filter.cc
    pipeline/processor.cc
    pipeline/subject_track.cc
    pipeline/worker_pool.cc
    output/publisher.cc
    output/skeleton_wire.cc
    output/viewer/viewer_messages.cc
    output/viewer/viewer_server.cc
  PUBLIC_LINKS mocap_input mocap_client mocap_kp2d_zmq mocap_denoise mocap_capture mocap_ik
               mocap_proto cppzmq spdlog::spdlog Threads::Threads
  PRIVATE_LINKS mocap_viewer_request yaml-cpp nlohmann_json::nlohmann_json)
target_compile_definitions(mocap_service PRIVATE ${MOCAP_SERVICE_DEFINITIONS})

# mocap_eval: the accuracy harness (the synthetic rig through the daemon's pipeline, against
# ground truth). Linked by the CLI and the tests, not by mocapd.
mocap_add_library(mocap_eval
  SOURCES eval/pipeline_evaluation.cc eval/multi_person_metrics.cc
  PUBLIC_LINKS mocap_service
  PRIVATE_LINKS nlohmann_json::nlohmann_json)

mocap_add_executable(mocapd
  SOURCES mocapd_main.cc
  LINKS mocap_service CLI11::CLI11)
target_compile_definitions(mocapd PRIVATE MOCAP_VERSION="${PROJECT_VERSION}")

# The `mocap` command line: one file of subcommands per area, registered in main.cc.
mocap_add_executable(mocap
  SOURCES
    cli/main.cc
    cli/bench_commands.cc
    cli/bvh_commands.cc
    cli/calib_commands.cc
    cli/client_commands.cc
    cli/denoise_commands.cc
    cli/eval_pipeline_commands.cc
    cli/ik_commands.cc
    cli/process_commands.cc
    cli/progress.cc
    cli/replay_commands.cc
    cli/session_commands.cc
    cli/split_options.cc
    cli/synth_commands.cc
  LINKS mocap_ik mocap_capture mocap_kp2d_zmq mocap_denoise mocap_service mocap_eval CLI11::CLI11
        nlohmann_json::nlohmann_json)
target_compile_definitions(mocap PRIVATE MOCAP_VERSION="${PROJECT_VERSION}")
# MOCAP_DATA_DIR, MOCAP_MODELS_DIR: the bundled clips, keypoint maps, default model and filters.
mocap_add_data_paths(mocap)

# Neither links libtorch: a model filter, `mocap train` and the like load libmocap_torch.so
# (denoise/torch_module.h), built with them.
add_dependencies(mocapd mocap_torch)
add_dependencies(mocap mocap_torch)

install(TARGETS mocapd mocap RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY "${MOCAP_DATA_DIR}/" DESTINATION "${MOCAP_INSTALL_SHARE}/data")
install(DIRECTORY "${MOCAP_MODELS_DIR}/" DESTINATION "${MOCAP_INSTALL_SHARE}/models" OPTIONAL)
install(DIRECTORY "${CMAKE_CURRENT_SOURCE_DIR}/clients/web/" DESTINATION "${MOCAP_INSTALL_SHARE}/web")
