<?xml version="1.0"?>
<!--
  Robot head of the DWmod co-simulation (REP-103: x forward, y left, z up).

  base_link (on the floor, fixed) - torso (fixed) - neck_pan (revolute about z, yaw)
  - neck_link - neck_tilt (revolute about y, pitch; positive pitch looks down)
  - head_link (sphere, radius 0.0875 m, centre 1.10 m above the floor)
    - left_mic_link  (fixed, +0.0875 m along the head's y axis)
    - right_mic_link (fixed, -0.0875 m along the head's y axis)
    - camera_link    (fixed, 0.095 m ahead of the head centre, looking along +x)

  The camera intrinsics (horizontal field of view, resolution, near/far planes) are in
  robot/camera.py (CameraIntrinsics). Joint velocity limits are nominal: PyBullet ignores
  them, robot/head.py passes the speed to the motor as maxVelocity.
-->
<robot name="dwmod_head">
  <material name="graphite"><color rgba="0.22 0.23 0.25 1"/></material>
  <material name="steel"><color rgba="0.62 0.64 0.67 1"/></material>
  <material name="shell"><color rgba="0.90 0.91 0.93 1"/></material>
  <material name="black"><color rgba="0.05 0.05 0.05 1"/></material>

  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0.025"/>
      <mass value="5.0"/>
      <inertia ixx="0.05" ixy="0" ixz="0" iyy="0.05" iyz="0" izz="0.1"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.025"/>
      <geometry><cylinder radius="0.20" length="0.05"/></geometry>
      <material name="graphite"/>
    </visual>
    <visual>
      <origin xyz="0 0 0.30"/>
      <geometry><cylinder radius="0.035" length="0.50"/></geometry>
      <material name="steel"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.025"/>
      <geometry><cylinder radius="0.20" length="0.05"/></geometry>
    </collision>
  </link>

  <joint name="torso_mount" type="fixed">
    <parent link="base_link"/>
    <child link="torso_link"/>
    <origin xyz="0 0 0.55"/>
  </joint>

  <link name="torso_link">
    <inertial>
      <origin xyz="0 0 0.225"/>
      <mass value="8.0"/>
      <inertia ixx="0.22" ixy="0" ixz="0" iyy="0.18" iyz="0" izz="0.13"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.225"/>
      <geometry><box size="0.22 0.36 0.45"/></geometry>
      <material name="shell"/>
    </visual>
    <collision>
      <origin xyz="0 0 0.225"/>
      <geometry><box size="0.22 0.36 0.45"/></geometry>
    </collision>
  </link>

  <joint name="neck_pan" type="revolute">
    <parent link="torso_link"/>
    <child link="neck_link"/>
    <origin xyz="0 0 0.45"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="20" velocity="6.0"/>
  </joint>

  <link name="neck_link">
    <inertial>
      <origin xyz="0 0 0.05"/>
      <mass value="0.2"/>
      <inertia ixx="0.0002" ixy="0" ixz="0" iyy="0.0002" iyz="0" izz="0.0001"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.05"/>
      <geometry><cylinder radius="0.03" length="0.10"/></geometry>
      <material name="steel"/>
    </visual>
  </link>

  <joint name="neck_tilt" type="revolute">
    <parent link="neck_link"/>
    <child link="head_link"/>
    <origin xyz="0 0 0.10"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.5235987755982988" upper="0.5235987755982988" effort="20" velocity="6.0"/>
  </joint>

  <link name="head_link">
    <inertial>
      <origin xyz="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.0046" ixy="0" ixz="0" iyy="0.0046" iyz="0" izz="0.0046"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0"/>
      <geometry><sphere radius="0.0875"/></geometry>
      <material name="shell"/>
    </visual>
    <collision>
      <origin xyz="0 0 0"/>
      <geometry><sphere radius="0.0875"/></geometry>
    </collision>
  </link>

  <joint name="left_mic_mount" type="fixed">
    <parent link="head_link"/>
    <child link="left_mic_link"/>
    <origin xyz="0 0.0875 0"/>
  </joint>

  <link name="left_mic_link">
    <inertial>
      <mass value="0.001"/>
      <inertia ixx="1e-7" ixy="0" ixz="0" iyy="1e-7" iyz="0" izz="1e-7"/>
    </inertial>
    <visual>
      <geometry><sphere radius="0.01"/></geometry>
      <material name="black"/>
    </visual>
  </link>

  <joint name="right_mic_mount" type="fixed">
    <parent link="head_link"/>
    <child link="right_mic_link"/>
    <origin xyz="0 -0.0875 0"/>
  </joint>

  <link name="right_mic_link">
    <inertial>
      <mass value="0.001"/>
      <inertia ixx="1e-7" ixy="0" ixz="0" iyy="1e-7" iyz="0" izz="1e-7"/>
    </inertial>
    <visual>
      <geometry><sphere radius="0.01"/></geometry>
      <material name="black"/>
    </visual>
  </link>

  <joint name="camera_mount" type="fixed">
    <parent link="head_link"/>
    <child link="camera_link"/>
    <origin xyz="0.095 0 0"/>
  </joint>

  <link name="camera_link">
    <inertial>
      <mass value="0.001"/>
      <inertia ixx="1e-7" ixy="0" ixz="0" iyy="1e-7" iyz="0" izz="1e-7"/>
    </inertial>
  </link>
</robot>
