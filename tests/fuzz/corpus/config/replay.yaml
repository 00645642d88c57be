input:
  source: replay
  replay:
    files: [fuzz/corpus/session/synth_3f_2cams.mocap]
    fast: true
