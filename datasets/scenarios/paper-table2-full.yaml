extends: _paper-common
name: paper-table2-full
description: "Table 2: (300, 50, 50) mm and (20, 20, 60) deg in the initial object frame"
suite: [paper]
task: {kind: displacement, frame: object, translation_mm: [300, 50, 50], rotation_deg: [20, 20, 60]}
