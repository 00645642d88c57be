mocap_add_test(service_tests
  SOURCES
    bounded_queue_test.cc
    client/client_test.cc
    client/coordinates_test.cc
    client/curve_keys_test.cc
    client/wire_test.cc
    config_test.cc
    mocapd_main_test.cc
    daemon_test.cc
    pose_filter_test.cc
    skeleton_wire_test.cc
    stats_test.cc
  LINKS mocap_service mocap_client)
target_compile_definitions(service_tests PRIVATE
  MOCAPD_EXECUTABLE="$<TARGET_FILE:mocapd>"
  MOCAP_EXECUTABLE="$<TARGET_FILE:mocap>")
add_dependencies(service_tests mocapd mocap)
