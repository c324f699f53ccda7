extends: _paper-common
name: paper-table2-trans
description: "Table 2: 300 mm along x in the initial object frame, towards the camera"
suite: [paper]
task: {kind: displacement, frame: object, translation_mm: [300, 0, 0], rotation_deg: [0, 0, 0]}
# What a team may adjust besides its calibration: the ranges `vservo tolerance` searches where the
# floor misses (declared, they change no run).
compensators:
  convergence.translation_mm: [0.3, 3.0]
  convergence.rotation_deg: [0.1, 1.0]
  convergence.iterations: [5, 40]
  servo.filter_frames: [1, 30]
