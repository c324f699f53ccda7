extends: _paper-common
name: paper-table1
description: "Table 1: an image to reach, learnt with the arm elsewhere; calibration errors leave no bias"
suite: [paper]
task:
  kind: image
  frame: reference
  learn_q: [0.154, 0.044, -0.098, 0.45, 0.75, 0.35]
