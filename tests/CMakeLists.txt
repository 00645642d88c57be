find_package(GTest REQUIRED)
include(GoogleTest)

add_subdirectory(ik)
add_subdirectory(capture)
add_subdirectory(service)
