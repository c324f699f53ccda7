extends: underwater-table2-trans-flat
name: underwater-table2-trans-flat-turbid
description: "underwater-table2-trans-flat in turbid water (attenuation 1.2/m, a veil of 90 grey levels, 60 particles of marine snow a frame); the controller keeps the in-air calibration"
water: {preset: turbid}
