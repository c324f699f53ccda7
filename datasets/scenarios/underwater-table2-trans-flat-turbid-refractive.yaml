extends: underwater-table2-trans-flat-turbid
name: underwater-table2-trans-flat-turbid-refractive
description: "underwater-table2-trans-flat-turbid (turbid water) with the controller believing the housing itself: the pose computed through the port"
believed_camera: refractive
