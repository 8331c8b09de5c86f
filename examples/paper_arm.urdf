<?xml version="1.0"?>
<!-- The paper's horizontal two-link arm (Ishii, Shen and Qu, section 5) with the 250 g
     payload, as URDF. Joints rotate about z; gravity acts along -z, so G = 0.
     The inertial values are chosen so that the arm's parameters are exactly Table 2's
     a(250 g) = [j1, j2, j3, d1, d2] = [0.2285, 0.0275, 0.0311, 0.0471, 0.0189]:
       link 2 (with payload): m = 0.4859375 kg, centre of mass s2 = 0.2 m,
         j3 = m l1 s2 = 0.0311, I2 = j2 - m s2^2 = 0.0080625 kg m^2;
       link 1: m1 = 1.897 kg (Table 1), s1 = 0.16 m,
         I1 = j1 - m2 l1^2 - m1 s1^2 = 0.2285 - 0.04976 - 0.0485632 = 0.1301768 kg m^2.
     The x and y moments do not enter planar motion. -->
<robot name="paper_two_link">
  <link name="base"/>
  <link name="link1">
    <inertial>
      <origin xyz="0.16 0 0" rpy="0 0 0"/>
      <mass value="1.897"/>
      <inertia ixx="0.001" ixy="0" ixz="0" iyy="0.02" iyz="0" izz="0.1301768"/>
    </inertial>
  </link>
  <link name="link2">
    <inertial>
      <origin xyz="0.2 0 0" rpy="0 0 0"/>
      <mass value="0.4859375"/>
      <inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.002" iyz="0" izz="0.0080625"/>
    </inertial>
  </link>
  <joint name="joint1" type="continuous">
    <parent link="base"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <dynamics damping="0.0471"/>
  </joint>
  <joint name="joint2" type="continuous">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0.32 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <dynamics damping="0.0189"/>
  </joint>
</robot>
