find_package(benchmark REQUIRED)

# ik_bench: BVH parse, forward kinematics and IK per frame (see the file's header).
mocap_add_benchmark(ik_bench SOURCES ik_bench.cc LINKS mocap_ik)

# capture_bench: triangulation per frame, synthetic rig frames per second (see its header).
mocap_add_benchmark(capture_bench SOURCES capture_bench.cc LINKS mocap_capture)
