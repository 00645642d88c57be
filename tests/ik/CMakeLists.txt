mocap_add_test(ik_tests
  SOURCES
    bvh_test.cc
    fk_test.cc
    keypoint_layout_test.cc
    keypoint_map_test.cc
    rotation_test.cc
    skeleton_test.cc
  LINKS mocap_ik)
