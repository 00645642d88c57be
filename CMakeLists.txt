cmake_minimum_required(VERSION 3.25)
project(mocapd VERSION 0.1.0 DESCRIPTION "Real-time markerless motion capture filter service"
        LANGUAGES CXX)

if(NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

set(CMAKE_CXX_STANDARD 17)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_POSITION_INDEPENDENT_CODE ON)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)

option(MOCAP_BUILD_TESTS "Build the GoogleTest suites" ON)
option(MOCAP_BUILD_BENCHMARKS "Build the Google Benchmark targets" ON)
set(MOCAP_SANITIZE "" CACHE STRING "Sanitizers to build with, e.g. address,undefined")
option(MOCAP_FUZZ "Build only the libFuzzer targets (needs clang)" OFF)

list(APPEND CMAKE_MODULE_PATH "${CMAKE_CURRENT_SOURCE_DIR}/cmake")
include(MocapHelpers)

if(MOCAP_SANITIZE)
  add_compile_options(-fsanitize=${MOCAP_SANITIZE} -fno-omit-frame-pointer)
  add_link_options(-fsanitize=${MOCAP_SANITIZE})
  # Under ASan, Eigen stops trusting glibc's 16-byte malloc alignment and switches to its own
  # aligned allocator, while the uninstrumented Debian libraries (Ceres) keep using malloc:
  # matrices allocated in one and freed in the other then look like heap overflows. Keep
  # Eigen's allocation identical on both sides.
  add_compile_definitions(EIGEN_MALLOC_ALREADY_ALIGNED=1)
endif()

# Where the data that ships with the product (demo clips, keypoint maps, models) lives.
set(MOCAP_DATA_DIR "${CMAKE_CURRENT_SOURCE_DIR}/data")
set(MOCAP_MODELS_DIR "${CMAKE_CURRENT_SOURCE_DIR}/models")

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(Threads REQUIRED)

if(MOCAP_FUZZ)
  # Coverage for libFuzzer in every library under fuzz, not just in each target's own file:
  # without it the fuzzer cannot see which branch of a reader an input reached.
  add_compile_options(-fsanitize=fuzzer-no-link)
endif()
add_subdirectory(proto)
add_subdirectory(ik)
if(MOCAP_FUZZ)
  # The readers under fuzz live in the modules below denoise, and in the service's input
  # (mocap_input: config and sources, no libtorch); nothing else is built.
  if(EXISTS "${CMAKE_CURRENT_SOURCE_DIR}/capture/CMakeLists.txt")
    add_subdirectory(capture)
  endif()
  add_subdirectory(service)
  add_subdirectory(tests/fuzz)
  return()
endif()
add_subdirectory(capture)
add_subdirectory(denoise)
add_subdirectory(service)

if(MOCAP_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()
if(MOCAP_BUILD_BENCHMARKS)
  add_subdirectory(bench)
endif()
