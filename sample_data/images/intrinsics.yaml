%YAML 1.2
---
image_width: 960
image_height: 540
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 864., 0., 491.01999999999998, 0., 864., 261.39999999999998,
       0., 0., 1. ]
distortion_coefficients: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data: [ -0.10000000000000001, 0.050000000000000003, 0.0001, -0.0001,
       0. ]
