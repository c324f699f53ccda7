extends: _paper-common
name: paper-table2-rot
description: "Table 2: 30 deg about z in the initial object frame (the cylinder's axis)"
suite: [paper]
task: {kind: displacement, frame: object, translation_mm: [0, 0, 0], rotation_deg: [0, 0, 30]}
