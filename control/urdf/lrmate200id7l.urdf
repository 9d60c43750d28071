<?xml version="1.0"?>
<!--
  FANUC LR Mate 200iD/7L, kinematic, collision and visual model (no meshes, no inertials).

  Transcribed from the ROS-Industrial kinematic table (ros-industrial/fanuc
  fanuc_lrmate200id_support/urdf/lrmate200id7l_macro.xacro, BSD; limits from operator's manual
  B-83494EN/03, J3 limits as corrected upstream in ae433d5), with the xacro expanded to radians.
  Same link and joint names as upstream. Joint limits are in the URDF (decoupled) J2/J3 convention:
  TP J3 = URDF J3 - J2.

  Collision geometry is ours: one cylinder per link, sized to the real arm's housings (outer
  dimensions from the datasheet drawings, rounded up). serocs reads each cylinder as a capsule with
  the same radius and axis length (the hemispherical caps add `radius` at both ends, which only
  makes the model more conservative).

  Visual geometry is separate and for display only (rviz's RobotModel, robot_description):
  boxes and cylinders standing in for the upstream meshes (fanuc_lrmate200id_support/meshes), sized
  from the public FANUC LR Mate 200iD/7L datasheet outline (J2 axis 330 mm above the mounting face,
  440 mm J2-J3, 420 mm J3-J5, 80 mm J5 to the flange, a base of about 0.2 m square) and rounded.
  FANUC yellow for the arm, dark grey for the base and the wrist. serocs's model loader reads the
  collision elements only, so editing a visual element never changes what the planners avoid;
  keep the visuals after the collision element of each link.
-->
<robot name="fanuc_lrmate200id7l">
  <!-- Colours of the visuals: FANUC yellow for the arm, dark grey for the base and the wrist. -->
  <material name="fanuc_yellow"><color rgba="1.0 0.82 0.0 1.0"/></material>
  <material name="fanuc_dark"><color rgba="0.15 0.15 0.15 1.0"/></material>
  <link name="base_link">
    <!-- J1 base casting: ~0.18 m diameter, up to the J1 turntable. -->
    <collision>
      <origin xyz="0 0 0.13" rpy="0 0 0"/>
      <geometry><cylinder radius="0.095" length="0.18"/></geometry>
    </collision>
    <!-- Visual: mounting plate and J1 base casting, dark. -->
    <visual>
      <origin xyz="0 0 0.015" rpy="0 0 0"/>
      <geometry><box size="0.20 0.20 0.03"/></geometry>
      <material name="fanuc_dark"/>
    </visual>
    <visual>
      <origin xyz="0 0 0.11" rpy="0 0 0"/>
      <geometry><cylinder radius="0.09" length="0.16"/></geometry>
      <material name="fanuc_dark"/>
    </visual>
  </link>
  <link name="link_1">
    <!-- J2 shoulder housing, its axis along the J2 axis (y), centred on J2. -->
    <collision>
      <origin xyz="0.05 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.085" length="0.10"/></geometry>
    </collision>
    <!-- Visual: J1 turntable and J2 shoulder housing (axis along y). -->
    <visual>
      <origin xyz="0 0 -0.09" rpy="0 0 0"/>
      <geometry><cylinder radius="0.09" length="0.10"/></geometry>
      <material name="fanuc_yellow"/>
    </visual>
    <visual>
      <origin xyz="0.05 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.075" length="0.19"/></geometry>
      <material name="fanuc_yellow"/>
    </visual>
  </link>
  <link name="link_2">
    <!-- Upper arm, J2 to J3 (0.44 m along z). -->
    <collision>
      <origin xyz="0 0 0.22" rpy="0 0 0"/>
      <geometry><cylinder radius="0.065" length="0.30"/></geometry>
    </collision>
    <!-- Visual: upper arm, J2 to J3, with the J3 hub. -->
    <visual>
      <origin xyz="0 0 0.22" rpy="0 0 0"/>
      <geometry><box size="0.08 0.10 0.40"/></geometry>
      <material name="fanuc_yellow"/>
    </visual>
    <visual>
      <origin xyz="0 0 0.44" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.06" length="0.13"/></geometry>
      <material name="fanuc_yellow"/>
    </visual>
  </link>
  <link name="link_3">
    <!-- J3 elbow casting with the J4 motor behind it, along x. -->
    <collision>
      <origin xyz="0.0 0 0.035" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.065" length="0.14"/></geometry>
    </collision>
    <!-- Visual: J3 elbow casting and the J4 motor behind it. -->
    <visual>
      <origin xyz="0 0 0.035" rpy="0 0 0"/>
      <geometry><box size="0.16 0.12 0.13"/></geometry>
      <material name="fanuc_yellow"/>
    </visual>
    <visual>
      <origin xyz="-0.115 0 0.035" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.045" length="0.09"/></geometry>
      <material name="fanuc_yellow"/>
    </visual>
  </link>
  <link name="link_4">
    <!-- Forearm tube, from the elbow to the wrist (J5 at 0.42 m along x). -->
    <collision>
      <origin xyz="0.23 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.05" length="0.24"/></geometry>
    </collision>
    <!-- Visual: forearm tube to the wrist. -->
    <visual>
      <origin xyz="0.23 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.042" length="0.30"/></geometry>
      <material name="fanuc_yellow"/>
    </visual>
  </link>
  <link name="link_5">
    <!-- Wrist unit around J5, up to the flange (0.08 m along x). -->
    <collision>
      <origin xyz="0.02 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.045" length="0.04"/></geometry>
    </collision>
    <!-- Visual: wrist unit, dark: J5 housing (axis along y) and the J6 neck. -->
    <visual>
      <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.042" length="0.09"/></geometry>
      <material name="fanuc_dark"/>
    </visual>
    <visual>
      <origin xyz="0.045 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.035" length="0.07"/></geometry>
      <material name="fanuc_dark"/>
    </visual>
  </link>
  <link name="link_6">
    <!-- J6 flange disk (ISO 9409-1-31.5-4-M5, ~0.04 m radius). -->
    <collision>
      <origin xyz="0.01 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.035" length="0.02"/></geometry>
    </collision>
    <!-- Visual: flange disk, dark. -->
    <visual>
      <origin xyz="0.005 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.03" length="0.01"/></geometry>
      <material name="fanuc_dark"/>
    </visual>
  </link>
  <link name="base"/>
  <link name="flange"/>
  <link name="tool0"/>

  <joint name="joint_1" type="revolute">
    <origin xyz="0 0 0.330" rpy="0 0 0"/>
    <parent link="base_link"/>
    <child link="link_1"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.967060" upper="2.967060" effort="0" velocity="6.457718"/>
  </joint>
  <joint name="joint_2" type="revolute">
    <origin xyz="0.050 0 0" rpy="0 0 0"/>
    <parent link="link_1"/>
    <child link="link_2"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.745329" upper="2.530727" effort="0" velocity="5.410521"/>
  </joint>
  <joint name="joint_3" type="revolute">
    <origin xyz="0 0 0.440" rpy="0 0 0"/>
    <parent link="link_2"/>
    <child link="link_3"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-1.221730" upper="3.717551" effort="0" velocity="7.155850"/>
  </joint>
  <joint name="joint_4" type="revolute">
    <origin xyz="0 0 0.035" rpy="0 0 0"/>
    <parent link="link_3"/>
    <child link="link_4"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-3.316126" upper="3.316126" effort="0" velocity="9.599311"/>
  </joint>
  <joint name="joint_5" type="revolute">
    <origin xyz="0.420 0 0" rpy="0 0 0"/>
    <parent link="link_4"/>
    <child link="link_5"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.181662" upper="2.181662" effort="0" velocity="9.512044"/>
  </joint>
  <joint name="joint_6" type="revolute">
    <origin xyz="0.080 0 0" rpy="0 0 0"/>
    <parent link="link_5"/>
    <child link="link_6"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-6.283185" upper="6.283185" effort="0" velocity="17.453293"/>
  </joint>
  <joint name="base_link-base" type="fixed">
    <origin xyz="0 0 0.330" rpy="0 0 0"/>
    <parent link="base_link"/>
    <child link="base"/>
  </joint>
  <joint name="joint_6-flange" type="fixed">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="link_6"/>
    <child link="flange"/>
  </joint>
  <joint name="link_6-tool0" type="fixed">
    <origin xyz="0 0 0" rpy="3.141592653589793 -1.5707963267948966 0"/>
    <parent link="link_6"/>
    <child link="tool0"/>
  </joint>
</robot>
