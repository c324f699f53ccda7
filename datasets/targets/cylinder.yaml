# A cylindrical end-effector with rings of white dots, like the paper's (section 3.1, Fig. 3).
# The cylinder's axis is the target's z axis, its radius 0.05 m; x points out of the cylinder at
# dot 0, so a camera facing dot 0 looks along -x. Three rings of eight dots at z = -0.04, 0, 0.04,
# the middle ring turned by 22.5 degrees. A dot's normal is the cylinder's outward normal: about
# half the dots hide behind the cylinder in any view. Dot 0 is larger and the top ring misses its
# dot at 225 degrees, which breaks the symmetry so that the correspondence is unique.
name: cylinder
dots:
  - {id: 0, xyz: [0.050000, 0.000000, -0.040], radius: 0.007, normal: [1.000000, 0.000000, 0]}
  - {id: 1, xyz: [0.035355, 0.035355, -0.040], radius: 0.005, normal: [0.707107, 0.707107, 0]}
  - {id: 2, xyz: [0.000000, 0.050000, -0.040], radius: 0.005, normal: [0.000000, 1.000000, 0]}
  - {id: 3, xyz: [-0.035355, 0.035355, -0.040], radius: 0.005, normal: [-0.707107, 0.707107, 0]}
  - {id: 4, xyz: [-0.050000, 0.000000, -0.040], radius: 0.005, normal: [-1.000000, 0.000000, 0]}
  - {id: 5, xyz: [-0.035355, -0.035355, -0.040], radius: 0.005, normal: [-0.707107, -0.707107, 0]}
  - {id: 6, xyz: [-0.000000, -0.050000, -0.040], radius: 0.005, normal: [-0.000000, -1.000000, 0]}
  - {id: 7, xyz: [0.035355, -0.035355, -0.040], radius: 0.005, normal: [0.707107, -0.707107, 0]}
  - {id: 8, xyz: [0.046194, 0.019134, 0.000], radius: 0.005, normal: [0.923880, 0.382683, 0]}
  - {id: 9, xyz: [0.019134, 0.046194, 0.000], radius: 0.005, normal: [0.382683, 0.923880, 0]}
  - {id: 10, xyz: [-0.019134, 0.046194, 0.000], radius: 0.005, normal: [-0.382683, 0.923880, 0]}
  - {id: 11, xyz: [-0.046194, 0.019134, 0.000], radius: 0.005, normal: [-0.923880, 0.382683, 0]}
  - {id: 12, xyz: [-0.046194, -0.019134, 0.000], radius: 0.005, normal: [-0.923880, -0.382683, 0]}
  - {id: 13, xyz: [-0.019134, -0.046194, 0.000], radius: 0.005, normal: [-0.382683, -0.923880, 0]}
  - {id: 14, xyz: [0.019134, -0.046194, 0.000], radius: 0.005, normal: [0.382683, -0.923880, 0]}
  - {id: 15, xyz: [0.046194, -0.019134, 0.000], radius: 0.005, normal: [0.923880, -0.382683, 0]}
  - {id: 16, xyz: [0.050000, 0.000000, 0.040], radius: 0.005, normal: [1.000000, 0.000000, 0]}
  - {id: 17, xyz: [0.035355, 0.035355, 0.040], radius: 0.005, normal: [0.707107, 0.707107, 0]}
  - {id: 18, xyz: [0.000000, 0.050000, 0.040], radius: 0.005, normal: [0.000000, 1.000000, 0]}
  - {id: 19, xyz: [-0.035355, 0.035355, 0.040], radius: 0.005, normal: [-0.707107, 0.707107, 0]}
  - {id: 20, xyz: [-0.050000, 0.000000, 0.040], radius: 0.005, normal: [-1.000000, 0.000000, 0]}
  - {id: 21, xyz: [-0.000000, -0.050000, 0.040], radius: 0.005, normal: [-0.000000, -1.000000, 0]}
  - {id: 22, xyz: [0.035355, -0.035355, 0.040], radius: 0.005, normal: [0.707107, -0.707107, 0]}
