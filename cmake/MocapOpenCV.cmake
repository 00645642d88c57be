# mocap::opencv: OpenCV's core and calib3d modules.
#
# Debian ships OpenCV's CMake package only with libopencv-dev (every module); the per-module
# packages scripts/install-deps.sh installs (libopencv-core-dev, libopencv-calib3d-dev) carry
# headers and libraries but no config file. Use the config file when there is one, otherwise
# find the headers and libraries directly.
if(TARGET mocap::opencv)
  return()
endif()

find_package(OpenCV 4 QUIET COMPONENTS core calib3d)
add_library(mocap::opencv INTERFACE IMPORTED GLOBAL)
if(OpenCV_FOUND)
  target_include_directories(mocap::opencv INTERFACE ${OpenCV_INCLUDE_DIRS})
  target_link_libraries(mocap::opencv INTERFACE opencv_core opencv_calib3d)
else()
  find_path(MOCAP_OPENCV_INCLUDE_DIR opencv2/calib3d.hpp PATH_SUFFIXES opencv4 REQUIRED)
  find_library(MOCAP_OPENCV_CORE_LIBRARY opencv_core REQUIRED)
  find_library(MOCAP_OPENCV_CALIB3D_LIBRARY opencv_calib3d REQUIRED)
  target_include_directories(mocap::opencv INTERFACE ${MOCAP_OPENCV_INCLUDE_DIR})
  target_link_libraries(mocap::opencv INTERFACE ${MOCAP_OPENCV_CALIB3D_LIBRARY}
                                                ${MOCAP_OPENCV_CORE_LIBRARY})
  message(STATUS "OpenCV (headers and libraries, no CMake package): ${MOCAP_OPENCV_INCLUDE_DIR}")
endif()
