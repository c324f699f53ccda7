extends: _paper-common
name: paper-fig6
description: "Fig. 6: (50, 50, -300) mm and (20, 15, -30) deg in the initial camera frame, the head turning"
suite: [paper]
task: {kind: displacement, frame: camera, translation_mm: [50, 50, -300], rotation_deg: [20, 15, -30]}
