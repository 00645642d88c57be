find_package(CLI11 REQUIRED)
find_package(cppzmq REQUIRED)
find_package(spdlog REQUIRED)
find_package(yaml-cpp REQUIRED)

include(GNUInstallDirs)
set(MOCAP_INSTALL_SHARE "${CMAKE_INSTALL_FULL_DATADIR}/mocapd")

# mocap_client: what a C++ subscriber needs (wire framing, the client, coordinate helpers).
mocap_add_library(mocap_client
  SOURCES
    client/client.cc
    client/coordinates.cc
    client/curve_keys.cc
    client/wire.cc
  PUBLIC_LINKS mocap_proto mocap_ik cppzmq)

# mocap_service: the daemon's parts, linked by mocapd, the mocap CLI and the tests.
mocap_add_library(mocap_service
  SOURCES
    config.cc
    config_reader.cc
    daemon.cc
    data_paths.cc
    logging.cc
    notifier.cc
    pose_filter.cc
    processor.cc
    publisher.cc
    skeleton_wire.cc
    source.cc
    stats.cc
  PUBLIC_LINKS mocap_client mocap_ik mocap_proto cppzmq spdlog::spdlog Threads::Threads
  PRIVATE_LINKS yaml-cpp)
target_compile_definitions(mocap_service PRIVATE
  MOCAP_VERSION="${PROJECT_VERSION}"
  MOCAP_SOURCE_DATA_DIR="${MOCAP_DATA_DIR}"
  MOCAP_SOURCE_MODELS_DIR="${MOCAP_MODELS_DIR}"
  MOCAP_INSTALL_DATA_DIR="${MOCAP_INSTALL_SHARE}/data"
  MOCAP_INSTALL_MODELS_DIR="${MOCAP_INSTALL_SHARE}/models")

mocap_add_executable(mocapd
  SOURCES mocapd_main.cc
  LINKS mocap_service CLI11::CLI11)
target_compile_definitions(mocapd PRIVATE MOCAP_VERSION="${PROJECT_VERSION}")

# The `mocap` command line: one file of subcommands per area, registered in main.cc.
mocap_add_executable(mocap
  SOURCES
    cli/main.cc
    cli/bvh_commands.cc
    cli/client_commands.cc
  LINKS mocap_ik mocap_service CLI11::CLI11)
target_compile_definitions(mocap PRIVATE MOCAP_VERSION="${PROJECT_VERSION}")

install(TARGETS mocapd mocap RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
install(DIRECTORY "${MOCAP_DATA_DIR}/" DESTINATION "${MOCAP_INSTALL_SHARE}/data")
install(DIRECTORY "${MOCAP_MODELS_DIR}/" DESTINATION "${MOCAP_INSTALL_SHARE}/models" OPTIONAL)
