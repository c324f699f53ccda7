extends: underwater-table1-flat-turbid
name: underwater-table1-flat-turbid-in-water
description: "underwater-table1-flat-turbid (turbid water) with the controller believing the pinhole a calibration under water finds (Lavest 2000)"
believed_camera: in-water
