%YAML:1.0
---
calibration_time: "Sat Dec 13 20:47:00 2025"
nr_of_frames: 25
image_width: 1920
image_height: 1080
board_width: 9
board_height: 6
square_size: 25.
fix_aspect_ratio: 1.
flags: 2
fisheye_model: 0
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 1142.0, 0., 961.5, 0., 1141.5, 538.75, 0., 0., 1. ]
distortion_coefficients: !!opencv-matrix
   rows: 5
   cols: 1
   dt: d
   data: [ -0.051, 0.0134, -0.00022, 0.00041, 0. ]
avg_reprojection_error: 2.8731e-01
