# The camera of ViSP's `cube` sequence (384x288). The sequence ships no calibration: px = py = 700 is
# the focal length under which the first face's twelve dots fit a plane best over the 80 frames
# (0.10 px RMS), the principal point is taken at the image centre.
image_width: 384
image_height: 288
camera_name: visp-cube
camera_matrix:
  rows: 3
  cols: 3
  data: [700.0, 0.0, 191.5, 0.0, 700.0, 143.5, 0.0, 0.0, 1.0]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [0.0, 0.0, 0.0, 0.0, 0.0]
