extends: _paper-common
name: paper-table1
description: "Table 1: an image to reach, learnt with the arm elsewhere; calibration errors leave no bias"
suite: [paper]
task:
  kind: image
  frame: reference
  # the arm where the image was learnt: (154, 44, -98) mm and (29.3, 6.9, 33.6) deg from the start in
  # R_Fm as the odometry measures it (with the hand-measured e_M_o), the displacement of the paper's Table 1
  learn_q: [0.2427, 0.0069, -0.1677, 0.57, 1.017, 0.04]
