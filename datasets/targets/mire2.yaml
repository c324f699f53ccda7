# A plate like the one of ViSP's mire-2 sequence: four dots at the corners of a square and a large
# dot at its centre, white on black. The dot centres are in the plate's frame, z = 0 on its face,
# metres; x and y lie in the plate and z points into it, so the face (every normal) looks along -z,
# as ViSP's object frames do: a camera facing the plate sees x right and y down.
name: mire2
dots:
  - {id: 0, xyz: [-0.05, -0.05, 0.0], radius: 0.006, normal: [0, 0, -1]}
  - {id: 1, xyz: [0.05, -0.05, 0.0], radius: 0.006, normal: [0, 0, -1]}
  - {id: 2, xyz: [0.05, 0.05, 0.0], radius: 0.006, normal: [0, 0, -1]}
  - {id: 3, xyz: [-0.05, 0.05, 0.0], radius: 0.006, normal: [0, 0, -1]}
  - {id: 4, xyz: [0.0, 0.0, 0.0], radius: 0.018, normal: [0, 0, -1]}
