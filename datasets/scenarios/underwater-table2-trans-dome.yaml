extends: paper-table2-trans
name: underwater-table2-trans-dome
description: "paper-table2-trans under water behind a dome port of 50 mm (the camera centre 2 mm aside and 3 mm ahead of its centre), clear sea water; the controller keeps the in-air calibration"
suite: [underwater]
camera: {housing: {kind: dome, medium_index: 1.34, offset: [0.002, 0.0, 0.003]}}
water: {preset: clear}
