extends: underwater-table1-flat
name: underwater-table1-flat-refractive
description: "underwater-table1-flat (clear water) with the controller believing the housing itself: the pose computed through the port"
believed_camera: refractive
