# The rig of calib/panda/poses.csv: a Panda (example-robot-data's panda.urdf) seen by the pan/tilt head,
# its poses made from the arm's forward model with panda_joint3 held at 0.3 (truth_joints.csv: the six
# other joints' values). For `vservo joints calib/panda/poses.csv --lock panda_joint3=0.3 --rig calib/panda/rig.yaml`.
# A pose is {t: [x, y, z] in metres, thetau: [ux, uy, uz] in radians}; a_M_b maps frame b to frame a.
pt_M_m:
  t: [0.1, 1.4, 0.2]
  thetau: [0.05000000000000001, -0.02, 1.5]
e_M_o:
  t: [0.01, -0.02, 0.09]
  thetau: [0.1, 0.2, -0.3]
pantilt:
  pan_axis: [0.0, 0.0, 1.0]
  tilt_axis: [1.0, 0.0, 0.0]
  pan_M_tilt:
    t: [0.0, 0.0, 0.08]
    thetau: [0.0, 0.0, 0.0]
  tilt_M_c:
    t: [0.0, 0.03, 0.05]
    thetau: [-1.5707963267948966, -0.0, -0.0]
