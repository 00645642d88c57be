input:
  source: openpose
  calibration: data/calib/anipose_calibration.toml
  layout: BODY_25
  openpose:
    dir: fuzz/corpus/openpose_json
    fps: 25
skeleton:
  bvh: data/bvh/bow_active_30f.bvh
  keypoint_map: "${MOCAP_DATA}/keypoint_maps/bandai_namco_body25.yaml"
