# Four AprilTags (36h11, ids 0-3) on a plate: black squares of 40 mm whose centres are 60 mm apart,
# at the corners of a square. The plate's frame is the tags' own (OpenCV's ArUco frame): the origin
# at the plate's centre, z out of its face towards a camera that sees it, x right and y up as printed;
# tag 0 is at the bottom left, 1 bottom right, 2 top right, 3 top left.
name: tag-plate
tags:
  - {id: 0, family: 36h11, size: 0.04, pose: {t: [-0.03, -0.03, 0.0]}}
  - {id: 1, family: 36h11, size: 0.04, pose: {t: [0.03, -0.03, 0.0]}}
  - {id: 2, family: 36h11, size: 0.04, pose: {t: [0.03, 0.03, 0.0]}}
  - {id: 3, family: 36h11, size: 0.04, pose: {t: [-0.03, 0.03, 0.0]}}
