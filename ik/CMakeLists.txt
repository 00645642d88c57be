find_package(yaml-cpp REQUIRED)

mocap_add_library(mocap_ik
  SOURCES
    bvh.cc
    fk.cc
    input_error.cc
    keypoint_layout.cc
    keypoint_map.cc
    rotation.cc
    skeleton.cc
  PUBLIC_LINKS mocap_proto Eigen3::Eigen
  PRIVATE_LINKS yaml-cpp)
