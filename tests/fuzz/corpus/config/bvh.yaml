input:
  source: bvh
  fps: 60
  bvh:
    clip: data/bvh/bow_active_30f.bvh
    loop: false
    speed: 2
skeleton:
  units: cm
filter:
  kind: one_euro
