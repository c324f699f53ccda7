extends: _paper-common
name: paper-peg-in-hole
description: "Section 3.3: reach the learnt image of the peg over the hole, then insert it 50 mm along its axis"
suite: [paper]
task:
  kind: image
  frame: object
  learn_q: [0.12, -0.06, -0.05, 0.2, 0.7, 0.25]
  then:
    - {frame: object, translation_mm: [0, 0, -50]}
