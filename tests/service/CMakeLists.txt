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
