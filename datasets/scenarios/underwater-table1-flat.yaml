extends: paper-table1
name: underwater-table1-flat
description: "paper-table1 under water behind a flat port (20 mm from the camera centre, 10 mm of glass), clear sea water; the controller keeps the in-air calibration"
suite: [underwater]
camera: {housing: {kind: flat, medium_index: 1.34}}
water: {preset: clear}
