# libFuzzer targets (clang only): configure with -DMOCAP_FUZZ=ON -DCMAKE_CXX_COMPILER=clang++.
# scripts/fuzz.sh builds and runs each from its committed seed corpus under corpus/<name>/.
function(mocap_add_fuzzer name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LINKS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_compile_options(${name} PRIVATE -fsanitize=fuzzer)
  target_link_options(${name} PRIVATE -fsanitize=fuzzer)
  target_compile_definitions(${name} PRIVATE MOCAP_DATA_DIR="${MOCAP_DATA_DIR}"
                                             MOCAP_FUZZ_TESTS_DIR="${PROJECT_SOURCE_DIR}/tests")
  target_link_libraries(${name} PRIVATE ${ARG_LINKS})
endfunction()

mocap_add_fuzzer(bvh_fuzz SOURCES bvh_fuzz.cc LINKS mocap_ik)
mocap_add_fuzzer(keypoint_map_fuzz SOURCES keypoint_map_fuzz.cc LINKS mocap_ik)
mocap_add_fuzzer(calibration_fuzz SOURCES calibration_fuzz.cc LINKS mocap_capture)
mocap_add_fuzzer(openpose_json_fuzz SOURCES openpose_json_fuzz.cc LINKS mocap_capture)
mocap_add_fuzzer(keypoints2d_fuzz SOURCES keypoints2d_fuzz.cc LINKS mocap_capture)
mocap_add_fuzzer(session_fuzz SOURCES session_fuzz.cc LINKS mocap_capture)
# A whole daemon config: YAML -> ParseConfig -> BuildInput (every file it names, the source).
mocap_add_fuzzer(config_fuzz SOURCES config_fuzz.cc LINKS mocap_input)

# The viewer's parsing of client messages and HTTP resources (service/output/viewer, which
# service/CMakeLists.txt adds before the fuzz build stops).
mocap_add_fuzzer(viewer_request_fuzz SOURCES viewer_request_fuzz.cc LINKS mocap_viewer_request)
