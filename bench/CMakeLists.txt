find_package(benchmark REQUIRED)

# capture: triangulation per frame, synthetic rig frames per second.
mocap_add_executable(capture_bench
  SOURCES capture_bench.cc
  LINKS mocap_capture benchmark::benchmark)
target_compile_definitions(capture_bench PRIVATE MOCAP_DATA_DIR="${MOCAP_DATA_DIR}")
