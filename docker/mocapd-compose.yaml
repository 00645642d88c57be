# mocapd in docker/compose.yaml: 8 detectors (the synthetic rig) over ZeroMQ, published to
# other containers (so CURVE), logs as JSON lines.
input:
  source: zmq
  calibration: /shared/rig.toml
  layout: HALPE_26
  fps: 30
  zmq:
    cameras:
      - {name: cam_01, endpoint: "tcp://synth:6000"}
      - {name: cam_02, endpoint: "tcp://synth:6000"}
      - {name: cam_03, endpoint: "tcp://synth:6000"}
      - {name: cam_04, endpoint: "tcp://synth:6000"}
      - {name: cam_05, endpoint: "tcp://synth:6000"}
      - {name: cam_06, endpoint: "tcp://synth:6000"}
      - {name: cam_07, endpoint: "tcp://synth:6000"}
      - {name: cam_08, endpoint: "tcp://synth:6000"}
skeleton:
  bvh: "${MOCAP_DATA}/clips/walk_normal.bvh"
  keypoint_map: "${MOCAP_DATA}/keypoint_maps/bandai_namco_halpe26.yaml"
publish:
  data_endpoint: "tcp://*:5570"
  control_endpoint: "tcp://*:5571"
  curve:
    secret_key_file: /shared/keys/server.secret
recording:
  dir: /var/lib/mocapd/recordings
logging:
  json: true
  stats_interval_s: 10
