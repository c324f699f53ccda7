extends: _paper-common
name: paper-peg-in-hole
description: "Section 3.3: reach the learnt image of the peg aligned over the post, then slide it 60 mm over the post under velocity control"
suite: [paper]
task:
  kind: image
  frame: object
  learn_q: [0.12, -0.06, -0.05, 0.2, 0.7, 0.25]
  # the insertion: along the target's z (the cylinder's axis), velocity-controlled from the goal
  then_velocity:
    - {duration_s: 3.0, frame: object, velocity_mm_s: [0, 0, -20]}
# the end effector's cylinder (5 cm radius) goes over a second one (4 cm): 10 mm of radial clearance
peg: {peg_radius_mm: 50, post_radius_mm: 40, depth_mm: 50}
