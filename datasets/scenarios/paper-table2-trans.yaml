extends: _paper-common
name: paper-table2-trans
description: "Table 2: 300 mm along x in the initial object frame, towards the camera"
suite: [paper]
task: {kind: displacement, frame: object, translation_mm: [300, 0, 0], rotation_deg: [0, 0, 0]}
