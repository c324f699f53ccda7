extends: underwater-table1-dome
name: underwater-table1-dome-in-water
description: "underwater-table1-dome (clear water) with the controller believing the pinhole a calibration under water finds (Lavest 2000)"
believed_camera: in-water
