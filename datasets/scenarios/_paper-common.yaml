# What the paper's scenarios share (section 3.2): the 6-dof Cartesian robot with the cylindrical
# end effector carrying the dots, seen from the side by a pan/tilt camera 1.3 m away. The target's
# x axis points at the camera, so a move along it changes the depth, where a wrong focal length
# scales the estimate (Table 2). The rig believed by the controller is off by a few cm and degrees;
# the hand-measured e_M_o is also what the odometry measures the achieved displacements with, as in
# the paper. The paper gives none of these numbers: the scene, the rig and its errors are ours,
# written before their rows were compared with the paper's, but for the one value in `fitted:`.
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
  # the yaw (thetau.2) is fitted, below; the rest as first written
  e_M_o: {t: [0.01, 0.005, -0.01], thetau: [0.015, 0.02, -0.16]}
fitted:
  - key: rig_error.e_M_o.thetau.2
    value: -0.16
    before: -0.01
    fitted_on: ["table2 paper-table2-trans actual ty_mm"]
    why: >-
      the odometry reads the achieved move through the believed e_M_o, and a yaw of the believed
      e_M_o turns the 300 mm move along x into y: 9.2 degrees give the paper's y of about 49 mm
    commit: 0979681
# The head's model is believed with errors too, as on a real rig, so that the rows with the head
# turning (PT) differ from the fixed-head ones: one draw (numpy seed 2002) from the default head
# tolerances (scenario.HeadTolerance), written down here. Not fitted to any row of the paper.
errors:
  head:
    pan_M_tilt: {t: [0.0004, -0.0038, 0.0004], thetau: [-0.0028, 0.0101, 0.0072]}
    tilt_M_c: {t: [0.0036, 0.0016, -0.0007], thetau: [-0.0263, -0.017, -0.0061]}
    pan_axis: [0.01, 0.0015, -0.003]
    tilt_axis: [0.0098, 0.0046, 0.0041]
    pan_offset: -0.0003
    tilt_offset: -0.0029
    pan_scale: 0.0012
    tilt_scale: 0.0037
q0: [0.0, 0.0, 0.0, 0.0, 0.5, 0.0]
pantilt0: [0.0, 0.0]
pixel_noise: 0.3
seed: 1
dt: 0.04
max_iterations: 1500
# converged when the error, averaged over 10 iterations, is within what 0.3 px of noise lets a pose tell
convergence: {translation_mm: 3.0, rotation_deg: 1.0, iterations: 10}
