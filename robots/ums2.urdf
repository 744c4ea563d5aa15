<?xml version="1.0"?>
<!--
  UMS-2 two-link Cartesian robot of Section 5 of the paper (Eq. 41).

  World axes: x is the paper's horizontal x, y the paper's vertical y, z points out of the
  paper's figure. Gravity is not part of the URDF; set it when loading (the paper's is
  [0, -9.8, 0] m/s^2).

  - joint `lift` (prismatic, axis world y) moves link `carriage` (m1 = 10 kg): q1 = y;
  - joint `reach` (prismatic, axis world x), mounted on the carriage, moves link `arm`
    (m2 = 10 kg): q2 = x;
  - frame `tool` is the contact point at the arm's tip; its position is [q2, q1, 0].

  With gravity [0, -9.8, 0]: M(q) = diag(m1 + m2, m2) = diag(beta2, beta1) and
  g(q) = [(m1 + m2) g, 0] = [beta2 g, 0], C = 0 (Eq. 41). The arm length d = 0.5 m is
  only visual: it does not enter the dynamics.
-->
<robot name="ums2">
  <material name="frame_grey"><color rgba="0.55 0.57 0.60 1.0"/></material>
  <material name="carriage_blue"><color rgba="0.20 0.40 0.75 1.0"/></material>
  <material name="arm_orange"><color rgba="0.90 0.55 0.15 1.0"/></material>

  <link name="base">
    <visual>
      <origin xyz="-0.75 0.0 0.0" rpy="0 0 0"/>
      <geometry><box size="0.06 2.2 0.06"/></geometry>
      <material name="frame_grey"/>
    </visual>
  </link>

  <joint name="lift" type="prismatic">
    <parent link="base"/>
    <child link="carriage"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.0" upper="1.0" effort="600.0" velocity="2.0"/>
  </joint>

  <link name="carriage">
    <inertial>
      <origin xyz="-0.75 0.0 0.0" rpy="0 0 0"/>
      <mass value="10.0"/>
      <inertia ixx="0.0417" ixy="0" ixz="0" iyy="0.0417" iyz="0" izz="0.0417"/>
    </inertial>
    <visual>
      <origin xyz="-0.75 0.0 0.0" rpy="0 0 0"/>
      <geometry><box size="0.16 0.16 0.16"/></geometry>
      <material name="carriage_blue"/>
    </visual>
  </link>

  <joint name="reach" type="prismatic">
    <parent link="carriage"/>
    <child link="arm"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1.0" upper="1.0" effort="300.0" velocity="2.0"/>
  </joint>

  <link name="arm">
    <inertial>
      <origin xyz="-0.25 0.0 0.0" rpy="0 0 0"/>
      <mass value="10.0"/>
      <inertia ixx="0.0050" ixy="0" ixz="0" iyy="0.2108" iyz="0" izz="0.2108"/>
    </inertial>
    <visual>
      <origin xyz="-0.25 0.0 0.0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.025" length="0.5"/></geometry>
      <material name="arm_orange"/>
    </visual>
  </link>

  <joint name="tool_joint" type="fixed">
    <parent link="arm"/>
    <child link="tool"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>

  <link name="tool">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.03"/></geometry>
      <material name="arm_orange"/>
    </visual>
  </link>
</robot>
