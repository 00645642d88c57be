find_package(benchmark REQUIRED)

mocap_add_executable(denoise_bench SOURCES denoise_bench.cc LINKS mocap_denoise benchmark::benchmark)
target_compile_definitions(denoise_bench PRIVATE MOCAP_DATA_DIR="${MOCAP_DATA_DIR}" MOCAP_MODELS_DIR="${MOCAP_MODELS_DIR}")
