find_package(CLI11 REQUIRED)

# The `mocap` command line: one file of subcommands per area, registered in main.cc.
mocap_add_executable(mocap
  SOURCES
    cli/main.cc
    cli/bvh_commands.cc
    cli/denoise_commands.cc
    cli/ik_commands.cc
    cli/progress.cc
  LINKS mocap_ik mocap_denoise CLI11::CLI11)
target_compile_definitions(mocap PRIVATE MOCAP_VERSION="${PROJECT_VERSION}")
# MOCAP_MODELS_DIR: the bundled default model and tuned filters.
mocap_add_data_paths(mocap)
