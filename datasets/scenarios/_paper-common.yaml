# What the paper's scenarios share (section 3.2): the 6-dof Cartesian robot with the cylindrical
# end effector carrying the dots, seen from the side by a pan/tilt camera 1.3 m away. The target's
# x axis points at the camera, so a move along it changes the depth, where a wrong focal length
# scales the estimate (Table 2). The rig believed by the controller is off by a few cm and degrees;
# the hand-measured e_M_o is also what the odometry measures the achieved displacements with, as in
# the paper, where its 9 degrees of yaw put about 49 mm of y on the 300 mm move along x.
robot: gantry6
target: cylinder
camera: {px: 1000.0, py: 1000.0, u0: 320.0, v0: 240.0, width: 640, height: 480}
rig:
  # the head stands 1.3 m along x from the base, its axes aligned with the base's
  pt_M_m: {t: [-1.3, -0.08, 0.10], thetau: [0.0, 0.0, 0.0]}
  # the dots' frame 10 cm down the cylinder from the flange; x out of the cylinder, z along it
  e_M_o: {t: [0.0, 0.0, -0.10], thetau: [0.0, 0.0, 0.0]}
  pantilt:
    pan_axis: [0, 0, 1]
    tilt_axis: [0, 1, 0]
    pan_M_tilt: {t: [0.0, 0.0, 0.05], thetau: [0.0, 0.0, 0.0]}
    # the camera looks along the head's -x with its image x along +y and image y down (-z)
    tilt_M_c: {t: [0.0, 0.0, 0.0], thetau: [-1.2091995761561452, -1.2091995761561452, 1.2091995761561452]}
rig_error:
  pt_M_m: {t: [0.03, -0.02, 0.02], thetau: [0.02, -0.015, 0.03]}
  e_M_o: {t: [0.004, 0.017, -0.01], thetau: [0.015, 0.02, -0.16]}
q0: [0.0, 0.0, 0.0, 0.0, 0.5, 0.0]
pantilt0: [0.0, 0.0]
pixel_noise: 0.3
seed: 1
dt: 0.04
max_iterations: 1500
# converged when the error, averaged over 10 iterations, is within what 0.3 px of noise lets a pose tell
convergence: {translation_mm: 3.0, rotation_deg: 1.0, iterations: 10}
