# The paper's cylinder (radius 50 mm, its axis the target's z axis, x out of it at the first face) as
# an octagonal prism with an AprilTag (36h11, ids 0-7, black squares of 30 mm) on each face, tag k
# at 45k degrees about z: its z axis (out of its face) the face's outward normal, its y axis the
# cylinder's. Two or three tags face any camera around it.
name: tag-cylinder
tags:
  - {id: 0, family: 36h11, size: 0.03, pose: {t: [0.050000, 0.000000, 0.000000], thetau: [1.209200, 1.209200, 1.209200]}}
  - {id: 1, family: 36h11, size: 0.03, pose: {t: [0.035355, 0.035355, 0.000000], thetau: [0.729011, 1.759988, 1.759988]}}
  - {id: 2, family: 36h11, size: 0.03, pose: {t: [0.000000, 0.050000, 0.000000], thetau: [0.000000, 2.221441, 2.221441]}}
  - {id: 3, family: 36h11, size: 0.03, pose: {t: [-0.035355, 0.035355, 0.000000], thetau: [0.729011, -1.759988, -1.759988]}}
  - {id: 4, family: 36h11, size: 0.03, pose: {t: [-0.050000, 0.000000, 0.000000], thetau: [1.209200, -1.209200, -1.209200]}}
  - {id: 5, family: 36h11, size: 0.03, pose: {t: [-0.035355, -0.035355, 0.000000], thetau: [1.482190, -0.613943, -0.613943]}}
  - {id: 6, family: 36h11, size: 0.03, pose: {t: [0.000000, -0.050000, 0.000000], thetau: [1.570796, 0.000000, 0.000000]}}
  - {id: 7, family: 36h11, size: 0.03, pose: {t: [0.035355, -0.035355, 0.000000], thetau: [1.482190, 0.613943, 0.613943]}}
