mocap_add_test(capture_tests
  SOURCES
    assignment_test.cc
    calibration_test.cc
    camera_test.cc
    frame_assembler_test.cc
    keypoint_message_test.cc
    openpose_json_test.cc
    people_tracker_test.cc
    reprojection_test.cc
    session_test.cc
    synthetic_rig_test.cc
    triangulation_test.cc
  LINKS mocap_capture)
