extends: underwater-table2-trans-flat
name: underwater-table2-trans-flat-in-water
description: "underwater-table2-trans-flat (clear water) with the controller believing the pinhole a calibration under water finds (Lavest 2000)"
believed_camera: in-water
