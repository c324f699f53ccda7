extends: underwater-table1-flat
name: underwater-table1-flat-in-water
description: "underwater-table1-flat (clear water) with the controller believing the pinhole a calibration under water finds (Lavest 2000)"
believed_camera: in-water
