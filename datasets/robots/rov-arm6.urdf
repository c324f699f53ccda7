<?xml version="1.0"?>
<!-- rov-arm6: a 6-revolute arm with a spherical wrist and about 1 m of reach, like an ROV manipulator.
     q1 turns the shoulder about z; q2 (shoulder) and q3 (elbow) about y, with a 0.5 m upper arm and a
     0.45 m forearm along x; the wrist is q4 about x (roll), q5 about y (pitch), q6 about x (roll), its
     axes meeting at the wrist centre; the flange is 0.1 m beyond it. Kinematics only. -->
<robot name="rov-arm6">
  <link name="base_link"/>
  <link name="shoulder"/>
  <link name="upper_arm"/>
  <link name="forearm"/>
  <link name="wrist_1"/>
  <link name="wrist_2"/>
  <link name="wrist_3"/>
  <link name="flange"/>
  <joint name="q1" type="revolute">
    <parent link="base_link"/><child link="shoulder"/>
    <origin xyz="0 0 0.2" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-3.0" upper="3.0" effort="100" velocity="1.0"/>
  </joint>
  <joint name="q2" type="revolute">
    <parent link="shoulder"/><child link="upper_arm"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.0" upper="2.0" effort="100" velocity="1.0"/>
  </joint>
  <joint name="q3" type="revolute">
    <parent link="upper_arm"/><child link="forearm"/>
    <origin xyz="0.5 0 0" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.8" upper="2.8" effort="100" velocity="1.0"/>
  </joint>
  <joint name="q4" type="revolute">
    <parent link="forearm"/><child link="wrist_1"/>
    <origin xyz="0.45 0 0" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-3.0" upper="3.0" effort="50" velocity="2.0"/>
  </joint>
  <joint name="q5" type="revolute">
    <parent link="wrist_1"/><child link="wrist_2"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-2.0" upper="2.0" effort="50" velocity="2.0"/>
  </joint>
  <joint name="q6" type="revolute">
    <parent link="wrist_2"/><child link="wrist_3"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-3.0" upper="3.0" effort="50" velocity="2.0"/>
  </joint>
  <joint name="flange_joint" type="fixed">
    <parent link="wrist_3"/><child link="flange"/>
    <origin xyz="0.1 0 0" rpy="0 0 0"/>
  </joint>
</robot>
