# Rough extrinsics of the rig (paper, section 2.1): hand-measured, a few cm and degrees off is expected.
# A pose is {t: [x, y, z] in metres, thetau: [ux, uy, uz] in radians (axis times angle)}.

# The manipulator base F_m in the pan/tilt base frame F_pt (hand-measured, constant).
pt_M_m: {t: [0.0, 0.35, 1.2], thetau: [0.0, 0.0, 1.5708]}

# The target (the dot pattern) in the end-effector frame (hand-measured, constant).
e_M_o: {t: [0.0, 0.0, 0.12], thetau: [0.0, 0.0, 0.0]}

# The head: pt_M_c(pan, tilt) = R(pan_axis, pan) * pan_M_tilt * R(tilt_axis, tilt) * tilt_M_c,
# with pan and tilt read from the head's odometry for every frame.
pantilt:
  pan_axis: [0, 0, 1]
  tilt_axis: [1, 0, 0]
  pan_M_tilt: {t: [0.0, 0.0, 0.08], thetau: [0.0, 0.0, 0.0]}
  tilt_M_c: {t: [0.0, 0.03, 0.05], thetau: [-1.5708, 0.0, 0.0]}
