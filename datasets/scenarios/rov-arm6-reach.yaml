# An ROV arm: rov-arm6 with the cylinder at its flange, watched by a pan/tilt camera on the vehicle.
name: rov-arm6-reach
description: "rov-arm6: (100, 100, 50) mm and 20 deg in the initial object frame, a rough rig and a hydraulic-like plant"
robot: rov-arm6
target: cylinder
camera: {px: 900.0, py: 900.0, u0: 320.0, v0: 240.0, width: 640, height: 480}
rig:
  # the camera 1.6 m in front of the base, level with the gripper 0.45 m below the shoulder; the
  # dots' cylinder 5 cm past the flange, across the forearm, its x looking back along the arm
  pt_M_m: {t: [-1.6, 0.0, 0.5], thetau: [0.0, 0.0, 0.0]}
  e_M_o: {t: [0.05, 0.0, 0.0], thetau: [-1.5707963267948966, 0.0, 0.0]}
  pantilt:
    pan_axis: [0, 0, 1]
    tilt_axis: [0, 1, 0]
    pan_M_tilt: {t: [0.0, 0.0, 0.05], thetau: [0.0, 0.0, 0.0]}
    tilt_M_c: {t: [0.0, 0.0, 0.0], thetau: [-1.2091995761561452, -1.2091995761561452, 1.2091995761561452]}
rig_error:
  pt_M_m: {t: [0.04, -0.03, 0.02], thetau: [0.02, -0.02, 0.03]}
  e_M_o: {t: [0.01, -0.01, 0.01], thetau: [0.02, 0.01, -0.02]}
q0: [0.0, 0.4, 1.2, 0.0, -1.6, 0.0]
task: {kind: displacement, frame: object, translation_mm: [100, 100, 50], rotation_deg: [0, 0, 20]}
plant: {gain_error: 0.1, dead_band: 0.002, saturation: 0.4, lag: 0.1, delay_steps: 1, noise: 0.001}
pixel_noise: 0.5
seed: 2
max_iterations: 2000
convergence: {translation_mm: 4.0, rotation_deg: 1.5, iterations: 10}
