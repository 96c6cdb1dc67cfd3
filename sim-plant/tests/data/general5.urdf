<?xml version="1.0"?>
<!-- A test robot with everything the reader supports and nothing aligned: a rotated base mount
     (fixed joint before the first revolute one), rotated joint frames, unnormalised and unaligned
     axes, inertial frames with rpy, full inertia tensors, a fixed bracket with its own mass
     mid-chain, and a fixed sensor plus tool after the last revolute joint (the tip). -->
<robot name="general5">
  <material name="grey"><color rgba="0.5 0.5 0.5 1"/></material>
  <link name="world"/>
  <link name="pedestal">
    <inertial><origin xyz="0 0 0.1"/><mass value="5"/><inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="mount" type="fixed">
    <parent link="world"/><child link="pedestal"/>
    <origin xyz="0.05 -0.02 0.3" rpy="0.2 -0.1 0.4"/>
  </joint>
  <link name="l1">
    <visual><geometry><box size="0.1 0.1 0.1"/></geometry><material name="grey"/></visual>
    <inertial>
      <origin xyz="0.02 0.01 0.05" rpy="0.3 0.1 -0.2"/>
      <mass value="1.7"/>
      <inertia ixx="0.02" iyy="0.025" izz="0.018" ixy="0.002" ixz="-0.001" iyz="0.0015"/>
    </inertial>
  </link>
  <joint name="j1" type="revolute">
    <parent link="pedestal"/><child link="l1"/>
    <origin xyz="0 0 0.1" rpy="0.1 0.2 0.3"/>
    <axis xyz="0.3 -0.5 0.8"/>
    <limit lower="-2" upper="2.5" effort="50" velocity="3"/>
    <dynamics damping="0.3" friction="0.2"/>
  </joint>
  <link name="l2">
    <inertial>
      <origin xyz="0.1 -0.02 0.08" rpy="-0.5 0.4 1.1"/>
      <mass value="1.2"/>
      <inertia ixx="0.011" iyy="0.009" izz="0.006" ixy="-0.001" ixz="0.0007" iyz="0.0004"/>
    </inertial>
  </link>
  <joint name="j2" type="revolute">
    <parent link="l1"/><child link="l2"/>
    <origin xyz="0.05 0 0.2" rpy="-0.4 0.3 0.1"/>
    <axis xyz="0 2 0"/>
    <limit lower="-1.5" upper="1.0" effort="40" velocity="3"/>
    <dynamics damping="0.2" friction="0.1"/>
  </joint>
  <link name="bracket">
    <inertial>
      <origin xyz="0.01 0.02 -0.03" rpy="0.7 -0.2 0.3"/>
      <mass value="0.4"/>
      <inertia ixx="0.0012" iyy="0.0010" izz="0.0008" ixy="0.0001" ixz="-0.0002" iyz="0.00005"/>
    </inertial>
  </link>
  <joint name="bracket_mount" type="fixed">
    <parent link="l2"/><child link="bracket"/>
    <origin xyz="0.1 0.02 -0.05" rpy="0.5 0 0.2"/>
  </joint>
  <link name="l3">
    <inertial>
      <origin xyz="0.0 0.05 0.1" rpy="0.2 0.2 0.2"/>
      <mass value="0.9"/>
      <inertia ixx="0.006" iyy="0.005" izz="0.003" ixy="0.0004" ixz="0.0003" iyz="-0.0002"/>
    </inertial>
  </link>
  <joint name="j3" type="revolute">
    <parent link="bracket"/><child link="l3"/>
    <origin xyz="0 0.03 0.15" rpy="0 -0.6 0.2"/>
    <axis xyz="1 1 0"/>
    <limit lower="-2.0" upper="2.0" effort="20" velocity="4"/>
    <dynamics damping="0.1" friction="0.05"/>
  </joint>
  <link name="l4">
    <inertial>
      <origin xyz="0.05 0 -0.02" rpy="0 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.002" iyy="0.0025" izz="0.0015" ixy="0.0003" ixz="0" iyz="0.0001"/>
    </inertial>
  </link>
  <joint name="j4" type="revolute">
    <parent link="l3"/><child link="l4"/>
    <origin xyz="0.2 0 0" rpy="1.2 0.1 -0.3"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-3" upper="3" effort="10" velocity="5"/>
  </joint>
  <link name="l5">
    <inertial>
      <origin xyz="0.0 0.03 0.02" rpy="0.1 0.9 0"/>
      <mass value="0.3"/>
      <inertia ixx="0.0007" iyy="0.0006" izz="0.0004" ixy="0" ixz="0.00005" iyz="0"/>
    </inertial>
  </link>
  <joint name="j5" type="revolute">
    <parent link="l4"/><child link="l5"/>
    <origin xyz="0.1 0.05 0" rpy="-0.3 0 0.8"/>
    <axis xyz="-0.2 0.1 0.97"/>
    <limit lower="-2.5" upper="2.5" effort="5" velocity="5"/>
    <dynamics damping="0.02" friction="0.01"/>
  </joint>
  <link name="sensor">
    <inertial><origin xyz="0 0 0.01"/><mass value="0.1"/><inertia ixx="0.0001" iyy="0.0001" izz="0.00015" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="sensor_mount" type="fixed">
    <parent link="l5"/><child link="sensor"/>
    <origin xyz="0 0 0.05" rpy="0 0 0.5"/>
  </joint>
  <link name="tool"/>
  <joint name="tool_mount" type="fixed">
    <parent link="sensor"/><child link="tool"/>
    <origin xyz="0.02 0 0.08" rpy="0.3 0 0"/>
  </joint>
</robot>
