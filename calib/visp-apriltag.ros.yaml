# The camera of ViSP's AprilTag test image (visp-images-data's AprilTag/AprilTag.pgm, 640x480), as
# ViSP's own AprilTag tests and tutorial give it; no distortion.
image_width: 640
image_height: 480
camera_name: visp-apriltag
camera_matrix: {rows: 3, cols: 3, data: [615.1674805, 0, 312.1889954, 0, 615.1675415, 243.4373779, 0, 0, 1]}
distortion_model: plumb_bob
distortion_coefficients: {rows: 1, cols: 5, data: [0, 0, 0, 0, 0]}
