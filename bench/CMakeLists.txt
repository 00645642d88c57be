find_package(benchmark REQUIRED)

# ik_bench: BVH parse, forward kinematics and IK per frame (see the file's header).
mocap_add_benchmark(ik_bench SOURCES ik_bench.cc LINKS mocap_ik)

# capture_bench: triangulation per frame, synthetic rig frames per second (see its header).
mocap_add_benchmark(capture_bench SOURCES capture_bench.cc LINKS mocap_capture)

# denoise_bench: streaming denoiser per frame and subject, network and classical filters.
mocap_add_benchmark(denoise_bench SOURCES denoise_bench.cc LINKS mocap_denoise)
add_dependencies(denoise_bench mocap_torch)  # loaded with dlopen by the model benchmarks

# startup_bench: wall time and peak RSS of `mocap --version`, `mocap bvh info`, `mocapd
# --version` (no libtorch) and `mocap model info` (loads it), each spawned per iteration.
mocap_add_benchmark(startup_bench SOURCES startup_bench.cc)
target_compile_definitions(startup_bench PRIVATE MOCAP_EXECUTABLE="$<TARGET_FILE:mocap>"
                           MOCAPD_EXECUTABLE="$<TARGET_FILE:mocapd>")
add_dependencies(startup_bench mocap mocapd)
