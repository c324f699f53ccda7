# Tag 18 of ViSP's AprilTag test image (36h11, a black square of 53 mm), the one it sees nearly
# frontally, as a target of its own: its pose is the tag's, in OpenCV's ArUco frame (ViSP's tag frame
# turned by π about z).
name: visp-apriltag-18
tags:
  - {id: 18, family: 36h11, size: 0.053}
