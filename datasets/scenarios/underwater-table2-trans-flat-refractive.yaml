extends: underwater-table2-trans-flat
name: underwater-table2-trans-flat-refractive
description: "underwater-table2-trans-flat (clear water) with the controller believing the housing itself: the pose computed through the port"
believed_camera: refractive
