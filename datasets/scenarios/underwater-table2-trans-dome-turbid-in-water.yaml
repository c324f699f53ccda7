extends: underwater-table2-trans-dome-turbid
name: underwater-table2-trans-dome-turbid-in-water
description: "underwater-table2-trans-dome-turbid (turbid water) with the controller believing the pinhole a calibration under water finds (Lavest 2000)"
believed_camera: in-water
