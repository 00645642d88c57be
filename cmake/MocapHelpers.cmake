# Helpers that keep every mocapd target alike.

set(MOCAP_WARNINGS -Wall -Wextra -Wpedantic -Wshadow=local -Wno-unused-parameter)

# mocap_add_library(NAME SOURCES ... [PUBLIC_LINKS ...] [PRIVATE_LINKS ...])
# A static library whose headers are included as "<folder>/<file>.h" from the source root.
function(mocap_add_library name)
  cmake_parse_arguments(ARG "" "" "SOURCES;PUBLIC_LINKS;PRIVATE_LINKS" ${ARGN})
  add_library(${name} STATIC ${ARG_SOURCES})
  target_include_directories(${name} PUBLIC ${PROJECT_SOURCE_DIR} ${PROJECT_BINARY_DIR})
  target_compile_options(${name} PRIVATE ${MOCAP_WARNINGS})
  target_link_libraries(${name} PUBLIC ${ARG_PUBLIC_LINKS} PRIVATE ${ARG_PRIVATE_LINKS})
endfunction()

# mocap_add_executable(NAME SOURCES ... [LINKS ...])
function(mocap_add_executable name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LINKS" ${ARGN})
  add_executable(${name} ${ARG_SOURCES})
  target_compile_options(${name} PRIVATE ${MOCAP_WARNINGS})
  target_link_libraries(${name} PRIVATE ${ARG_LINKS})
endfunction()

# mocap_add_data_paths(TARGET): where the committed fixtures, shipped data and models are.
function(mocap_add_data_paths name)
  target_compile_definitions(${name} PRIVATE
    MOCAP_TEST_DATA_DIR="${PROJECT_SOURCE_DIR}/tests/data"
    MOCAP_DATA_DIR="${MOCAP_DATA_DIR}"
    MOCAP_MODELS_DIR="${MOCAP_MODELS_DIR}")
endfunction()

# mocap_add_test(NAME SOURCES ... [LINKS ...]): one GoogleTest binary per module folder.
function(mocap_add_test name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LINKS" ${ARGN})
  mocap_add_executable(${name} SOURCES ${ARG_SOURCES}
    LINKS ${ARG_LINKS} GTest::gtest GTest::gmock GTest::gtest_main)
  mocap_add_data_paths(${name})
  gtest_discover_tests(${name} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
endfunction()

# mocap_add_benchmark(NAME SOURCES ... [LINKS ...]): a Google Benchmark binary under bench/.
function(mocap_add_benchmark name)
  cmake_parse_arguments(ARG "" "" "SOURCES;LINKS" ${ARGN})
  mocap_add_executable(${name} SOURCES ${ARG_SOURCES} LINKS ${ARG_LINKS} benchmark::benchmark)
  mocap_add_data_paths(${name})
endfunction()
