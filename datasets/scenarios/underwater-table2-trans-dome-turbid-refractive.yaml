extends: underwater-table2-trans-dome-turbid
name: underwater-table2-trans-dome-turbid-refractive
description: "underwater-table2-trans-dome-turbid (turbid water) with the controller believing the housing itself: the pose computed through the port"
believed_camera: refractive
