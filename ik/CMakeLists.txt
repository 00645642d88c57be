find_package(yaml-cpp REQUIRED)
find_package(Ceres REQUIRED)

mocap_add_library(mocap_ik
  SOURCES
    bvh.cc
    fk.cc
    ik_cost.cc
    ik_eval.cc
    ik_solver.cc
    input_error.cc
    keypoint_layout.cc
    keypoint_map.cc
    resample.cc
    rigid_fit.cc
    rotation.cc
    skeleton.cc
  PUBLIC_LINKS mocap_proto Eigen3::Eigen
  PRIVATE_LINKS yaml-cpp Ceres::ceres)
