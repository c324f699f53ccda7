"""From images to poses: the dot tracker, its automatic start, the pose and the camera's calibration."""
