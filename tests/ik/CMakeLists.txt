find_package(Ceres REQUIRED)

mocap_add_test(ik_tests
  SOURCES
    bvh_test.cc
    fk_test.cc
    ik_cost_test.cc
    ik_eval_test.cc
    ik_solver_test.cc
    keypoint_layout_test.cc
    keypoint_map_test.cc
    resample_test.cc
    rigid_fit_test.cc
    rotation_test.cc
    skeleton_test.cc
  LINKS mocap_ik Ceres::ceres)
