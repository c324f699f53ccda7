extends: underwater-table1-dome
name: underwater-table1-dome-turbid
description: "underwater-table1-dome in turbid water (attenuation 1.2/m, a veil of 90 grey levels, 60 particles of marine snow a frame); the controller keeps the in-air calibration"
water: {preset: turbid}
