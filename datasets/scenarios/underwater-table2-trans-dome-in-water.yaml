extends: underwater-table2-trans-dome
name: underwater-table2-trans-dome-in-water
description: "underwater-table2-trans-dome (clear water) with the controller believing the pinhole a calibration under water finds (Lavest 2000)"
believed_camera: in-water
