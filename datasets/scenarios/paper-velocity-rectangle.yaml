extends: _paper-common
name: paper-velocity-rectangle
description: "Fig. 7: velocity control along a 100 mm rectangle in the reference frame's x-y plane, then a turn about the object axis"
suite: [paper]
task:
  kind: velocity
  frame: reference
  repeat: 2
  segments:
    - {duration_s: 2.0, velocity_mm_s: [50, 0, 0]}
    - {duration_s: 2.0, velocity_mm_s: [0, 50, 0]}
    - {duration_s: 2.0, velocity_mm_s: [-50, 0, 0]}
    - {duration_s: 2.0, velocity_mm_s: [0, -50, 0]}
    - {duration_s: 2.0, frame: object, rotation_deg_s: [0, 0, 10]}
