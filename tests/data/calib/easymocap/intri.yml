%YAML:1.0
---
names:
  - "cam_01"
  - "cam_02"
  - "cam_03"
  - "cam_04"
K_cam_01: !!opencv-matrix
  rows: 3
  cols: 3
  dt: d
  data: [1137.25, 0.0, 958.125, 0.0, 1139.5, 541.25, 0.0, 0.0, 1.0]
H_cam_01: 1080
W_cam_01: 1920
dist_cam_01: !!opencv-matrix
  rows: 1
  cols: 5
  dt: d
  data: [-0.047, 0.0121, 0.00031, -0.00052, 0.0]
K_cam_02: !!opencv-matrix
  rows: 3
  cols: 3
  dt: d
  data: [1142.0, 0.0, 961.5, 0.0, 1141.5, 538.75, 0.0, 0.0, 1.0]
H_cam_02: 1080
W_cam_02: 1920
dist_cam_02: !!opencv-matrix
  rows: 1
  cols: 5
  dt: d
  data: [-0.051, 0.0134, -0.00022, 0.00041, 0.0]
K_cam_03: !!opencv-matrix
  rows: 3
  cols: 3
  dt: d
  data: [1128.75, 0.0, 955.0, 0.0, 1130.25, 544.5, 0.0, 0.0, 1.0]
H_cam_03: 1080
W_cam_03: 1920
dist_cam_03: !!opencv-matrix
  rows: 1
  cols: 5
  dt: d
  data: [-0.043, 0.0098, 0.00018, 0.00027, 0.0]
K_cam_04: !!opencv-matrix
  rows: 3
  cols: 3
  dt: d
  data: [1150.5, 0.0, 963.25, 0.0, 1149.0, 536.0, 0.0, 0.0, 1.0]
H_cam_04: 1080
W_cam_04: 1920
dist_cam_04: !!opencv-matrix
  rows: 1
  cols: 5
  dt: d
  data: [-0.055, 0.0142, -0.00035, -0.00019, 0.0]
