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
# What a team may adjust besides its calibration: the ranges `vservo tolerance` searches where the
# floor misses (declared, they change no run).
compensators:
  convergence.translation_mm: [0.3, 3.0]
  convergence.rotation_deg: [0.1, 1.0]
  convergence.iterations: [5, 40]
  servo.filter_frames: [1, 30]
