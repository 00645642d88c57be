input:
  source: synthetic
  synthetic:
    clip: data/bvh/walk_turn_left_90f.bvh
    distractor_clip: data/bvh/bow_active_30f.bvh
    cameras: 4
    seed: 3
skeleton:
  bvh: data/bvh/wave_left_original_20f.bvh
  keypoint_map: "${MOCAP_DATA}/keypoint_maps/bandai_namco_halpe26.yaml"
filter:
  kind: none
