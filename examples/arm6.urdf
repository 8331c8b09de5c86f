<?xml version="1.0"?>
<!-- A 6-joint arm with the layout of the UR family (shoulder pan, shoulder lift, elbow,
     three wrist joints), about 1 m of reach, gravity along -z. Generated once by a short
     script; the values are plausible, not a particular product's. -->
<robot name="arm6">
  <link name="base"/>
  <link name="shoulder_link">
    <inertial>
      <origin xyz="0 0 0.0" rpy="0 0 0"/>
      <mass value="3.7"/>
      <inertia ixx="0.0103" ixy="0" ixz="0" iyy="0.0103" iyz="0" izz="0.0067"/>
    </inertial>
  </link>
  <link name="upper_arm">
    <inertial>
      <origin xyz="0.21 0 0.0" rpy="0 0 0"/>
      <mass value="8.4"/>
      <inertia ixx="0.0151" ixy="0" ixz="0" iyy="0.1339" iyz="0" izz="0.1339"/>
    </inertial>
  </link>
  <link name="forearm">
    <inertial>
      <origin xyz="0.19 0 0.0" rpy="0 0 0"/>
      <mass value="2.3"/>
      <inertia ixx="0.0041" ixy="0" ixz="0" iyy="0.0312" iyz="0" izz="0.0312"/>
    </inertial>
  </link>
  <link name="wrist1">
    <inertial>
      <origin xyz="0 0 0.0" rpy="0 0 0"/>
      <mass value="1.2"/>
      <inertia ixx="0.0022" ixy="0" ixz="0" iyy="0.0022" iyz="0" izz="0.002"/>
    </inertial>
  </link>
  <link name="wrist2">
    <inertial>
      <origin xyz="0 0 0.0" rpy="0 0 0"/>
      <mass value="1.2"/>
      <inertia ixx="0.0022" ixy="0" ixz="0" iyy="0.0022" iyz="0" izz="0.002"/>
    </inertial>
  </link>
  <link name="wrist3">
    <inertial>
      <origin xyz="0 0 0.02" rpy="0 0 0"/>
      <mass value="0.25"/>
      <inertia ixx="0.0002" ixy="0" ixz="0" iyy="0.0002" iyz="0" izz="0.0002"/>
    </inertial>
  </link>
  <joint name="shoulder_pan" type="revolute">
    <parent link="base"/>
    <child link="shoulder_link"/>
    <origin xyz="0 0 0.089" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.1" upper="3.1" effort="150" velocity="3.14"/>
    <dynamics damping="0.2"/>
  </joint>
  <joint name="shoulder_lift" type="revolute">
    <parent link="shoulder_link"/>
    <child link="upper_arm"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.1" upper="3.1" effort="150" velocity="3.14"/>
    <dynamics damping="0.2"/>
  </joint>
  <joint name="elbow" type="revolute">
    <parent link="upper_arm"/>
    <child link="forearm"/>
    <origin xyz="0.425 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.1" upper="3.1" effort="150" velocity="3.14"/>
    <dynamics damping="0.1"/>
  </joint>
  <joint name="wrist_1" type="revolute">
    <parent link="forearm"/>
    <child link="wrist1"/>
    <origin xyz="0.392 0 0.109" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.1" upper="3.1" effort="150" velocity="3.14"/>
    <dynamics damping="0.05"/>
  </joint>
  <joint name="wrist_2" type="revolute">
    <parent link="wrist1"/>
    <child link="wrist2"/>
    <origin xyz="0 -0.095 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.1" upper="3.1" effort="150" velocity="3.14"/>
    <dynamics damping="0.05"/>
  </joint>
  <joint name="wrist_3" type="revolute">
    <parent link="wrist2"/>
    <child link="wrist3"/>
    <origin xyz="0 0.082 0" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.1" upper="3.1" effort="150" velocity="3.14"/>
    <dynamics damping="0.02"/>
  </joint>
</robot>
