<?xml version="1.0"?>
<!--
  The paper's two-link arm, equation (45): Liu Jinkun's planar 2R manipulator
  with p = [2.9, 0.76, 0.87, 3.04, 0.87].

  The arm moves in the vertical x-z plane; both joints turn about -y, so q = 0
  is the arm stretched horizontally along +x and a positive angle lifts it.
  With gravity 9.8 m/s^2 along -z, Pinocchio's H(q), C(q, v) and G(q) equal (45)
  to round-off. Derivation of every number below: docs/two_link_arm.md.

    l1 = 1.0 m      (p3 = p5 forces l1 = 1)
    lc1 = 0.5 m, m1 = 2.6 kg, I1 = 0.51 kg m^2   (about link 1's centre of mass)
    lc2 = 0.5 m, m2 = 1.74 kg, I2 = 0.325 kg m^2 (about link 2's centre of mass)
-->
<robot name="two_link">
  <material name="blue"><color rgba="0.2 0.4 0.8 1"/></material>
  <material name="orange"><color rgba="0.9 0.5 0.1 1"/></material>
  <material name="grey"><color rgba="0.5 0.5 0.5 1"/></material>

  <link name="base">
    <visual>
      <geometry><cylinder radius="0.06" length="0.12"/></geometry>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <material name="grey"/>
    </visual>
  </link>

  <joint name="joint1" type="revolute">
    <parent link="base"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="500" velocity="20"/>
  </joint>

  <link name="link1">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="2.6"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.51" iyz="0" izz="0.51"/>
    </inertial>
    <visual>
      <origin xyz="0.5 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.04" length="1.0"/></geometry>
      <material name="blue"/>
    </visual>
  </link>

  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="1.0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="500" velocity="20"/>
  </joint>

  <link name="link2">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="1.74"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.325" iyz="0" izz="0.325"/>
    </inertial>
    <visual>
      <origin xyz="0.5 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.035" length="1.0"/></geometry>
      <material name="orange"/>
    </visual>
  </link>

  <joint name="tip_joint" type="fixed">
    <parent link="link2"/>
    <child link="tip"/>
    <origin xyz="1.0 0 0" rpy="0 0 0"/>
  </joint>
  <link name="tip"/>
</robot>
