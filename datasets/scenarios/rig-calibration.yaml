extends: _paper-common
name: rig-calibration
description: "A calibration run for `vservo calibrate rig`: the end effector turns about three axes and moves, the head follows"
task:
  kind: velocity
  frame: object
  segments:
    - {duration_s: 1.5, rotation_deg_s: [12, 0, 0]}
    - {duration_s: 1.5, rotation_deg_s: [0, 12, 0], velocity_mm_s: [0, 40, 0]}
    - {duration_s: 1.5, rotation_deg_s: [0, 0, 15], velocity_mm_s: [0, 0, 40]}
    - {duration_s: 1.5, rotation_deg_s: [-12, -12, 0], velocity_mm_s: [60, 0, 0]}
