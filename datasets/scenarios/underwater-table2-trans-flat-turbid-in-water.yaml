extends: underwater-table2-trans-flat-turbid
name: underwater-table2-trans-flat-turbid-in-water
description: "underwater-table2-trans-flat-turbid (turbid water) with the controller believing the pinhole a calibration under water finds (Lavest 2000)"
believed_camera: in-water
