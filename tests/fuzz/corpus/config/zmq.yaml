input:
  source: zmq
  calibration: data/calib/pose2sim_calib.toml
  layout: HALPE_26
  fps: 30
  zmq:
    cameras:
      - {name: cam_01, endpoint: "tcp://127.0.0.1:6001"}
      - {name: cam_02, endpoint: "tcp://127.0.0.1:6002"}
skeleton:
  bvh: data/bvh/walk_turn_left_90f.bvh
  keypoint_map: "${MOCAP_DATA}/keypoint_maps/bandai_namco_halpe26.yaml"
filter:
  kind: gaussian
  lookahead: 2
