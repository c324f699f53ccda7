# The camera of ViSP's mire-2 sequence (384x288). The sequence ships no calibration: px = py = 820
# is the focal length under which the plate's four corner dots fit a square best (0.56 px RMS), and
# the principal point is taken at the image centre. Good enough for poses, not for metrology.
image_width: 384
image_height: 288
camera_name: mire2
camera_matrix:
  rows: 3
  cols: 3
  data: [820.0, 0.0, 192.0, 0.0, 820.0, 144.0, 0.0, 0.0, 1.0]
distortion_model: plumb_bob
distortion_coefficients:
  rows: 1
  cols: 5
  data: [0.0, 0.0, 0.0, 0.0, 0.0]
