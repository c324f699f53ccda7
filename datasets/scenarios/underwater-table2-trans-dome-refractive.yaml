extends: underwater-table2-trans-dome
name: underwater-table2-trans-dome-refractive
description: "underwater-table2-trans-dome (clear water) with the controller believing the housing itself: the pose computed through the port"
believed_camera: refractive
