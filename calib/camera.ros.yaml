image_width: 640
image_height: 480
camera_name: camera
camera_matrix:
  rows: 3
  cols: 3
  data: [550.0428347009422, 0.0, 308.9704263722822, 0.0, 542.3749930159229, 245.69372629432638, 0.0, 0.0, 1.0]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [0.052105528369665914, -0.16100313898323027, 0.0, 0.0, 0.0]
rectification_matrix:
  rows: 3
  cols: 3
  data: [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
projection_matrix:
  rows: 3
  cols: 4
  data: [550.0428347009422, 0.0, 308.9704263722822, 0.0, 0.0, 542.3749930159229, 245.69372629432638, 0.0, 0.0, 0.0, 1.0, 0.0]
