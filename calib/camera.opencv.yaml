%YAML 1.2
---
image_width: 640
image_height: 480
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 550.04283470094219, 0., 308.97042637228219, 0.,
       542.37499301592288, 245.69372629432638, 0., 0., 1. ]
distortion_coefficients: !!opencv-matrix
   rows: 5
   cols: 1
   dt: d
   data: [ 0.052105528369665914, -0.16100313898323027, 0., 0., 0. ]
