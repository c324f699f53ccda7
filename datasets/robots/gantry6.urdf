<?xml version="1.0"?>
<!-- gantry6: a 6-dof Cartesian robot with a 3-revolute wrist, like the one of the paper's experiments
     (section 3.2; ViSP models it as vpAfma6). Prismatic x, y, z over 1.35 m, 1.1 m and 0.95 m, then a
     Z-X-Z wrist (q4 about z, q5 about x, q6 about z) with a 7 cm offset from the q5 axis to the flange.
     Kinematics only: no meshes, no inertias worth the name. -->
<robot name="gantry6">
  <link name="base_link"/>
  <link name="carriage_x"/>
  <link name="carriage_y"/>
  <link name="carriage_z"/>
  <link name="wrist_1"/>
  <link name="wrist_2"/>
  <link name="wrist_3"/>
  <link name="flange"/>
  <joint name="x" type="prismatic">
    <parent link="base_link"/><child link="carriage_x"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-0.7" upper="0.65" effort="1000" velocity="0.5"/>
  </joint>
  <joint name="y" type="prismatic">
    <parent link="carriage_x"/><child link="carriage_y"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-0.6" upper="0.5" effort="1000" velocity="0.5"/>
  </joint>
  <joint name="z" type="prismatic">
    <parent link="carriage_y"/><child link="carriage_z"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-0.5" upper="0.45" effort="1000" velocity="0.5"/>
  </joint>
  <joint name="q4" type="revolute">
    <parent link="carriage_z"/><child link="wrist_1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-2.73" upper="2.73" effort="100" velocity="1.5"/>
  </joint>
  <joint name="q5" type="revolute">
    <parent link="wrist_1"/><child link="wrist_2"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-0.1" upper="2.48" effort="100" velocity="1.5"/>
  </joint>
  <joint name="q6" type="revolute">
    <parent link="wrist_2"/><child link="wrist_3"/>
    <origin xyz="0 0 -0.07" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-1.59" upper="1.59" effort="100" velocity="1.5"/>
  </joint>
  <joint name="flange_joint" type="fixed">
    <parent link="wrist_3"/><child link="flange"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>
</robot>
