extends: paper-table2-trans
name: underwater-table2-trans-flat
description: "paper-table2-trans under water behind a flat port (20 mm from the camera centre, 10 mm of glass), clear sea water; the controller keeps the in-air calibration"
suite: [underwater]
camera: {housing: {kind: flat, medium_index: 1.34}}
water: {preset: clear}
