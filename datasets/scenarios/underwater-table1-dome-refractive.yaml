extends: underwater-table1-dome
name: underwater-table1-dome-refractive
description: "underwater-table1-dome (clear water) with the controller believing the housing itself: the pose computed through the port"
believed_camera: refractive
