<?xml version="1.0"?>
<!--
  Two-link planar free-floating space manipulator of Crain & Ulrich,
  "Nonlinear Optimal Trajectory Planning for Free-Floating Space Manipulators
  using a Gauss Pseudospectral Method", Table 1:

    body            i   a_i (m)  b_i (m)  m_i (kg)  I_i (kg m^2)
    base satellite  0   -        0.5      1100      183
    link 1          1   0.5      0.5      25        2.5
    link 2          2   0.5      0.5      25        2.5

  a_i is the distance from joint i to the centre of mass (CM) of link i;
  b_i is the distance from the CM of body i to the next joint (for the base,
  from its CM to the shoulder), so the link lengths are L_i = a_i + b_i = 1.0 m.
  The paper gives one moment of inertia per body, about the axis normal to the
  plane of motion: it is Izz here.  The motion is planar (all joints about z),
  so Ixx and Iyy never enter the dynamics; they are chosen so that each body
  is a physical rigid body (positive definite, triangle inequality holds).

  Frames: the massless root link "world" carries a planar joint (x, y, yaw
  about z) to the base; its origin is the base CM, as in the paper where
  r_0 = (x_0, y_0) is the servicer CM and q_0 its attitude.
-->
<robot name="crain_ulrich_2dof">

  <!-- Inertial frame: massless root of the planar floating joint. -->
  <link name="world"/>

  <joint name="base_float" type="planar">
    <parent link="world"/>
    <child link="base"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
  </joint>

  <!--
    Base satellite, Table 1 body 0: m_0 = 1100 kg, I_0 = 183 kg m^2 (Izz).
    CM at the link origin.  Ixx = Iyy = Izz = 183 kg m^2 is a homogeneous cube
    of side s with m s^2 / 6 = 183, i.e. s = 0.999 m; the visual is that 1 m
    cube, so the shoulder at b_0 = 0.5 m sits on the middle of its +x face.
  -->
  <link name="base">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1100.0"/>
      <inertia ixx="183.0" ixy="0" ixz="0" iyy="183.0" iyz="0" izz="183.0"/>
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

  <!--
    Shoulder: b_0 = 0.5 m from the base CM along base x.
    Bounds from the paper's box constraints: |q_1| <= pi/2, |tau_1| <= 3 N m.
    The paper gives no rate bound; 1 rad/s is far above what its 4 s
    manoeuvre needs.
  -->
  <joint name="shoulder" type="revolute">
    <parent link="base"/>
    <child link="link1"/>
    <origin xyz="0.5 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.5707963267948966" upper="1.5707963267948966" effort="3.0" velocity="1.0"/>
  </joint>

  <!--
    Link 1, Table 1 body 1: m_1 = 25 kg, I_1 = 2.5 kg m^2 (Izz), CM at
    a_1 = 0.5 m along the link x.  Ixx = 0.8333, Iyy = Izz = 2.5 is a solid
    cylinder along x of length 1.0 m and radius 0.258 m
    (Iyy = Izz = m (3 r^2 + L^2) / 12 = 2.5, Ixx = m r^2 / 2).
    The visual cylinder is slimmer than that equivalent body, for readability;
    it spans the link from joint 1 (x = 0) to joint 2 (x = L_1 = 1.0 m).
  -->
  <link name="link1">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="25.0"/>
      <inertia ixx="0.8333333333333334" ixy="0" ixz="0" iyy="2.5" iyz="0" izz="2.5"/>
    </inertial>
    <visual>
      <!-- A URDF cylinder lies along its z axis: pitch by pi/2 puts it along x. -->
      <origin xyz="0.5 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry>
        <cylinder radius="0.06" length="1.0"/>
      </geometry>
      <material name="arm_grey">
        <color rgba="0.6 0.6 0.65 1.0"/>
      </material>
    </visual>
  </link>

  <!--
    Elbow: L_1 = a_1 + b_1 = 0.5 + 0.5 = 1.0 m along link 1 x.
    Bounds: |q_2| <= pi/2, |tau_2| <= 3 N m (paper's box constraints).
  -->
  <joint name="elbow" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="1.0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.5707963267948966" upper="1.5707963267948966" effort="3.0" velocity="1.0"/>
  </joint>

  <!--
    Link 2, Table 1 body 2: m_2 = 25 kg, I_2 = 2.5 kg m^2 (Izz), CM at
    a_2 = 0.5 m along the link x; Ixx, Iyy as for link 1.
  -->
  <link name="link2">
    <inertial>
      <origin xyz="0.5 0 0" rpy="0 0 0"/>
      <mass value="25.0"/>
      <inertia ixx="0.8333333333333334" ixy="0" ixz="0" iyy="2.5" iyz="0" izz="2.5"/>
    </inertial>
    <visual>
      <origin xyz="0.5 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry>
        <cylinder radius="0.06" length="1.0"/>
      </geometry>
      <material name="arm_grey">
        <color rgba="0.6 0.6 0.65 1.0"/>
      </material>
    </visual>
  </link>

  <!-- End effector: L_2 = a_2 + b_2 = 1.0 m along link 2 x (massless frame). -->
  <joint name="ee_fixed" type="fixed">
    <parent link="link2"/>
    <child link="end_effector"/>
    <origin xyz="1.0 0 0" rpy="0 0 0"/>
  </joint>

  <link name="end_effector"/>

</robot>
