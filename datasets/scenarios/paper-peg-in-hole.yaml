extends: _paper-common
name: paper-peg-in-hole
description: "Section 3.3: reach the learnt image of the peg aligned over the post, then slide it 70 mm down its axis under velocity control, 50 mm of them over the post"
suite: [paper]
task:
  kind: image
  frame: object
  learn_q: [0.12, -0.06, -0.05, 0.2, 0.7, 0.25]
  # the insertion: along the target's z (the cylinder's axis), velocity-controlled from the goal:
  # 70 mm, the 20 mm the learnt image holds the peg above the post and the 50 mm it must go over it
  then_velocity:
    - {duration_s: 3.5, frame: object, velocity_mm_s: [0, 0, -20]}
# the end effector's cylinder (5 cm radius, the paper's) goes over a second one (4 cm, the paper's):
# 10 mm of radial clearance. The rest is ours: the depth, and the learnt posture 20 mm above the
# post's top, so that the approach from q0 (whose rim starts 10.6 mm below the level of the learnt
# one, 110 mm off the axis) stays above the post
peg: {peg_radius_mm: 50, post_radius_mm: 40, depth_mm: 50, above_mm: 20}
