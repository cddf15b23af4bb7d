<?xml version="1.0"?>
<!--
  A hand-written three-link planar free-floating manipulator (a user's "own arm"
  for benchmarks/bench_own_arm.py; issue 10), in the style of
  robots/crain_ulrich_2dof.urdf:

    body     m (kg)  L (m)  CM from its joint (m)  Izz about CM (kg m^2)
    base     500     -      -                      83.33  (1 m cube: m s^2 / 6)
    link 1   15      1.0    0.5                    1.25   (slender rod m L^2 / 12)
    link 2   10      0.8    0.4                    0.5333
    link 3    5      0.6    0.3                    0.15

  The shoulder sits 0.5 m from the base CM along base x (middle of the +x face).
  Torque limits 5 / 4 / 2 N m; joint limits +-2.5 rad.  All joints about z, so
  Ixx and Iyy never enter the dynamics; they make each body a physical solid
  (a cylinder along x of radius 0.05 m: Ixx = m r^2 / 2, Iyy = Izz).

  Frames: the massless root link "world" carries a planar joint (x, y, yaw) to
  the base, whose origin is the base CM.
-->
<robot name="planar_3link">

  <link name="world"/>

  <joint name="base_float" type="planar">
    <parent link="world"/>
    <child link="base"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
  </joint>

  <!-- Base: 500 kg, a homogeneous 1 m cube (I = m s^2 / 6 = 83.33 kg m^2). -->
  <link name="base">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="500.0"/>
      <inertia ixx="83.333333333333333" ixy="0" ixz="0" iyy="83.333333333333333" iyz="0" izz="83.333333333333333"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <box size="1.0 1.0 1.0"/>
      </geometry>
      <material name="servicer_gold">
        <color rgba="0.85 0.70 0.25 1.0"/>
      </material>
    </visual>
  </link>

  <!-- Shoulder: 0.5 m from the base CM along base x; |tau| <= 5 N m. -->
  <joint name="shoulder" type="revolute">
    <parent link="base"/>
    <child link="link1"/>
    <origin xyz="0.5 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.5" upper="2.5" effort="5.0" velocity="2.0"/>
  </joint>

  <!-- Link 1: 15 kg, 1.0 m, rod inertia 15 * 1.0^2 / 12 = 1.25 kg m^2. -->
  <link name="link1">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="15.0"/>
      <inertia ixx="0.01875" ixy="0" ixz="0" iyy="1.25" iyz="0" izz="1.25"/>
    </inertial>
    <visual>
      <origin xyz="0.5 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry>
        <cylinder radius="0.05" length="1.0"/>
      </geometry>
      <material name="arm_grey">
        <color rgba="0.6 0.6 0.65 1.0"/>
      </material>
    </visual>
  </link>

  <!-- Elbow: at the end of link 1 (1.0 m); |tau| <= 4 N m. -->
  <joint name="elbow" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="1.0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.5" upper="2.5" effort="4.0" velocity="2.0"/>
  </joint>

  <!-- Link 2: 10 kg, 0.8 m, rod inertia 10 * 0.8^2 / 12 = 0.5333 kg m^2. -->
  <link name="link2">
    <inertial>
      <origin xyz="0.4 0 0" rpy="0 0 0"/>
      <mass value="10.0"/>
      <inertia ixx="0.0125" ixy="0" ixz="0" iyy="0.53333333333333333" iyz="0" izz="0.53333333333333333"/>
    </inertial>
    <visual>
      <origin xyz="0.4 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry>
        <cylinder radius="0.05" length="0.8"/>
      </geometry>
      <material name="arm_grey">
        <color rgba="0.6 0.6 0.65 1.0"/>
      </material>
    </visual>
  </link>

  <!-- Wrist: at the end of link 2 (0.8 m); |tau| <= 2 N m. -->
  <joint name="wrist" type="revolute">
    <parent link="link2"/>
    <child link="link3"/>
    <origin xyz="0.8 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.5" upper="2.5" effort="2.0" velocity="2.0"/>
  </joint>

  <!-- Link 3: 5 kg, 0.6 m, rod inertia 5 * 0.6^2 / 12 = 0.15 kg m^2. -->
  <link name="link3">
    <inertial>
      <origin xyz="0.3 0 0" rpy="0 0 0"/>
      <mass value="5.0"/>
      <inertia ixx="0.00625" ixy="0" ixz="0" iyy="0.15" iyz="0" izz="0.15"/>
    </inertial>
    <visual>
      <origin xyz="0.3 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry>
        <cylinder radius="0.05" length="0.6"/>
      </geometry>
      <material name="arm_grey">
        <color rgba="0.6 0.6 0.65 1.0"/>
      </material>
    </visual>
  </link>

  <!-- End effector: the tip of link 3 (massless frame). -->
  <joint name="ee_fixed" type="fixed">
    <parent link="link3"/>
    <child link="end_effector"/>
    <origin xyz="0.6 0 0" rpy="0 0 0"/>
  </joint>

  <link name="end_effector"/>

</robot>
