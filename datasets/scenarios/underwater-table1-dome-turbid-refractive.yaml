extends: underwater-table1-dome-turbid
name: underwater-table1-dome-turbid-refractive
description: "underwater-table1-dome-turbid (turbid water) with the controller believing the housing itself: the pose computed through the port"
believed_camera: refractive
