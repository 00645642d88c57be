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

# Denoiser commands (service/cli/denoise_commands.cc).
add_test(NAME mocap_model_info COMMAND mocap model info ${PROJECT_SOURCE_DIR}/models/default.pt)
set_tests_properties(mocap_model_info PROPERTIES PASS_REGULAR_EXPRESSION "unet1d widths [0-9,]+ .* parameters")
add_test(NAME mocap_denoise_file
  COMMAND mocap denoise ${PROJECT_SOURCE_DIR}/data/clips/wave_both_hands.bvh
          ${CMAKE_CURRENT_BINARY_DIR}/wave_denoised.bvh --lookahead 4 --add-noise random --seed 3)
set_tests_properties(mocap_denoise_file PROPERTIES PASS_REGULAR_EXPRESSION "176 frames denoised \\(model, lookahead 4\\)")
add_test(NAME mocap_denoise_paper_noise_needs_donor
  COMMAND mocap denoise ${PROJECT_SOURCE_DIR}/data/clips/wave_both_hands.bvh
          ${CMAKE_CURRENT_BINARY_DIR}/unused.bvh --add-noise paper)
set_tests_properties(mocap_denoise_paper_noise_needs_donor PROPERTIES PASS_REGULAR_EXPRESSION "--spike-donor")
# A folder holding another skeleton's file: the error names it.
add_test(NAME mocap_eval_denoise_mixed_skeletons
  COMMAND mocap eval-denoise --data ${PROJECT_SOURCE_DIR}/tests/data/bvh --split train --no-model)
set_tests_properties(mocap_eval_denoise_mixed_skeletons PROPERTIES PASS_REGULAR_EXPRESSION "tiny[a-z_]*.bvh: skeleton differs")
add_test(NAME mocap_train_without_dev_files
  COMMAND mocap train --data ${PROJECT_SOURCE_DIR}/data/clips --out ${CMAKE_CURRENT_BINARY_DIR}/never.pt)
set_tests_properties(mocap_train_without_dev_files PROPERTIES PASS_REGULAR_EXPRESSION "no .bvh files in the dev split")
