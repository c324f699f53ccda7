extends: underwater-table1-flat-turbid
name: underwater-table1-flat-turbid-refractive
description: "underwater-table1-flat-turbid (turbid water) with the controller believing the housing itself: the pose computed through the port"
believed_camera: refractive
