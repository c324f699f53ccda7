extends: underwater-table1-dome-turbid
name: underwater-table1-dome-turbid-in-water
description: "underwater-table1-dome-turbid (turbid water) with the controller believing the pinhole a calibration under water finds (Lavest 2000)"
believed_camera: in-water
