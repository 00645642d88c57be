mocap_add_test(capture_tests
  SOURCES
    calibration_test.cc
    camera_test.cc
  LINKS mocap_capture)
