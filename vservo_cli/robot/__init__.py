"""The arm and the head: URDF models, forward and inverse kinematics, the pan/tilt rig."""
