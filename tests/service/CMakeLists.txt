mocap_add_test(service_tests
  SOURCES
    kp2d_zmq_test.cc
  LINKS mocap_kp2d_zmq)

# The capture commands of the `mocap` CLI, end to end on the committed fixtures.
set(CALIB_DIR ${PROJECT_SOURCE_DIR}/tests/data/calib)
add_test(NAME cli.calib_info_json
         COMMAND mocap calib info ${CALIB_DIR}/anipose_calibration.toml --units mm --json)
set_tests_properties(cli.calib_info_json PROPERTIES PASS_REGULAR_EXPRESSION
  "\"cameras\": \\[[^]]*\"name\": \"A\",[^]]*\"size\": \\[[^]]*1920,[^]]*1080[^]]*\\],[^]]*\"fx\": 1170.0,")
add_test(NAME cli.calib_info_bad_file
         COMMAND mocap calib info ${CALIB_DIR}/malformed/matrix_2x3@13.toml)
set_tests_properties(cli.calib_info_bad_file PROPERTIES WILL_FAIL TRUE)
add_test(NAME cli.calib_info_bad_file_message
         COMMAND mocap calib info ${CALIB_DIR}/malformed/matrix_2x3@13.toml)
set_tests_properties(cli.calib_info_bad_file_message PROPERTIES PASS_REGULAR_EXPRESSION
  "matrix_2x3@13.toml:13: camera 'cam_02': matrix: expected 3x3, got 2x3")
add_test(NAME cli.synth_session_info
         COMMAND sh -c "rm -rf \"$1\" && \"$0\" synth --frames 20 --seed 3 --session-out \"$1/s.mocap\" --json-out \"$1/json\" && \"$0\" session info \"$1/s.mocap\" && \"$0\" calib info \"$1/json/calibration/Calib.toml\""
                 $<TARGET_FILE:mocap> ${CMAKE_CURRENT_BINARY_DIR}/synth_cli_test)
set_tests_properties(cli.synth_session_info PROPERTIES PASS_REGULAR_EXPRESSION
  "20 ground-truth frames.*cam_08: 1920x1080 px")

# Command-line checks of the `mocap` tool.
add_test(NAME mocap_ik_eval
  COMMAND mocap ik eval ${PROJECT_SOURCE_DIR}/tests/data/bvh/bow_active_30f.bvh
          --map ${PROJECT_SOURCE_DIR}/data/keypoint_maps/bandai_namco_halpe26.yaml --noise-cm 1)
# One line per file: 30 frames, all solved, initialised once.
set_tests_properties(mocap_ik_eval PROPERTIES PASS_REGULAR_EXPRESSION "bow_active_30f.bvh 30 30 1 ")
add_test(NAME mocap_ik_eval_bad_map
  COMMAND mocap ik eval ${PROJECT_SOURCE_DIR}/tests/data/bvh/bow_active_30f.bvh
          --map ${PROJECT_SOURCE_DIR}/tests/data/bvh/tiny.bvh)
# The error names the file and line.
set_tests_properties(mocap_ik_eval_bad_map PROPERTIES PASS_REGULAR_EXPRESSION "tiny.bvh:[0-9]+: not valid YAML")
