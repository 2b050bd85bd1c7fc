<?xml version="1.0"?>
<!-- quadcore default robot: an ANYmal-C-class quadruped written for this project from
     published figures (about 50 kg, hips at (+-0.30, +-0.10) m, thigh 0.285 m, shank 0.35 m
     to the foot centre, 80 N m joints, 3 cm foot spheres). Primitive geometry only.
     Frames: x forward, y left, z up. Leg joints: HAA about x, HFE and KFE about y. -->
<robot name="quadcore_dog">
  <material name="body"><color rgba="0.22 0.24 0.28 1"/></material>
  <material name="leg"><color rgba="0.93 0.45 0.12 1"/></material>
  <material name="joint"><color rgba="0.35 0.37 0.40 1"/></material>
  <material name="foot"><color rgba="0.08 0.08 0.08 1"/></material>
  <link name="base">
    <inertial>
      <origin xyz="0.0000 0.0000 0.0000" rpy="0 0 0"/>
      <mass value="27.0"/>
      <inertia ixx="0.209700" ixy="0" ixz="0" iyy="0.814500" iyz="0" izz="0.909000"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.58 0.26 0.16"/></geometry>
      <material name="body"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.58 0.26 0.16"/></geometry>
    </collision>
  </link>
  <joint name="base_to_battery" type="fixed">
    <parent link="base"/>
    <child link="battery"/>
    <origin xyz="0 0 -0.04" rpy="0 0 0"/>
  </joint>
  <link name="battery">
    <inertial>
      <origin xyz="0.0000 0.0000 0.0000" rpy="0 0 0"/>
      <mass value="3.0"/>
      <inertia ixx="0.004500" ixy="0" ixz="0" iyy="0.023400" iyz="0" izz="0.026100"/>
    </inertial>
  </link>
  <joint name="base_to_imu" type="fixed">
    <parent link="base"/>
    <child link="imu_link"/>
    <origin xyz="0.05 0 0.06" rpy="0 0 0"/>
  </joint>
  <link name="imu_link"/>
  <joint name="LF_HAA" type="revolute">
    <parent link="base"/>
    <child link="LF_HIP"/>
    <origin xyz="0.300 0.100 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.72" upper="0.72" effort="80" velocity="8.5"/>
  </joint>
  <link name="LF_HIP">
    <inertial>
      <origin xyz="0.0400 0.0400 0.0000" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.003600" ixy="0" ixz="0" iyy="0.003467" iyz="0" izz="0.003467"/>
    </inertial>
    <visual>
      <origin xyz="0.030 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.06" length="0.10"/></geometry>
      <material name="joint"/>
    </visual>
  </link>
  <joint name="LF_HFE" type="revolute">
    <parent link="LF_HIP"/>
    <child link="LF_THIGH"/>
    <origin xyz="0.060 0.085 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.6" upper="2.2" effort="80" velocity="8.5"/>
  </joint>
  <link name="LF_THIGH">
    <inertial>
      <origin xyz="0.0000 0.0500 -0.1200" rpy="0 0 0"/>
      <mass value="2.2"/>
      <inertia ixx="0.015551" ixy="0" ixz="0" iyy="0.015551" iyz="0" izz="0.001320"/>
    </inertial>
    <visual>
      <origin xyz="0 0.050 -0.1425" rpy="0 0 0"/>
      <geometry><box size="0.06 0.06 0.285"/></geometry>
      <material name="leg"/>
    </visual>
    <visual>
      <origin xyz="0 0.050 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.055" length="0.12"/></geometry>
      <material name="joint"/>
    </visual>
  </link>
  <joint name="LF_KFE" type="revolute">
    <parent link="LF_THIGH"/>
    <child link="LF_SHANK"/>
    <origin xyz="0 0.100 -0.285" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.7" upper="0.1" effort="80" velocity="8.5"/>
  </joint>
  <link name="LF_SHANK">
    <inertial>
      <origin xyz="0.0000 0.0000 -0.1500" rpy="0 0 0"/>
      <mass value="0.55"/>
      <inertia ixx="0.005688" ixy="0" ixz="0" iyy="0.005688" iyz="0" izz="0.000147"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.175" rpy="0 0 0"/>
      <geometry><box size="0.04 0.04 0.35"/></geometry>
      <material name="leg"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.16" rpy="0 0 0"/>
      <geometry><box size="0.04 0.04 0.30"/></geometry>
    </collision>
  </link>
  <joint name="LF_shank_to_foot" type="fixed">
    <parent link="LF_SHANK"/>
    <child link="LF_FOOT"/>
    <origin xyz="0 0 -0.35" rpy="0 0 0"/>
  </joint>
  <link name="LF_FOOT">
    <inertial>
      <origin xyz="0.0000 0.0000 0.0000" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="0.000036" ixy="0" ixz="0" iyy="0.000036" iyz="0" izz="0.000036"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.03"/></geometry>
      <material name="foot"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.03"/></geometry>
    </collision>
  </link>
  <joint name="RF_HAA" type="revolute">
    <parent link="base"/>
    <child link="RF_HIP"/>
    <origin xyz="0.300 -0.100 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.72" upper="0.72" effort="80" velocity="8.5"/>
  </joint>
  <link name="RF_HIP">
    <inertial>
      <origin xyz="0.0400 -0.0400 0.0000" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.003600" ixy="0" ixz="0" iyy="0.003467" iyz="0" izz="0.003467"/>
    </inertial>
    <visual>
      <origin xyz="0.030 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.06" length="0.10"/></geometry>
      <material name="joint"/>
    </visual>
  </link>
  <joint name="RF_HFE" type="revolute">
    <parent link="RF_HIP"/>
    <child link="RF_THIGH"/>
    <origin xyz="0.060 -0.085 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.6" upper="2.2" effort="80" velocity="8.5"/>
  </joint>
  <link name="RF_THIGH">
    <inertial>
      <origin xyz="0.0000 -0.0500 -0.1200" rpy="0 0 0"/>
      <mass value="2.2"/>
      <inertia ixx="0.015551" ixy="0" ixz="0" iyy="0.015551" iyz="0" izz="0.001320"/>
    </inertial>
    <visual>
      <origin xyz="0 -0.050 -0.1425" rpy="0 0 0"/>
      <geometry><box size="0.06 0.06 0.285"/></geometry>
      <material name="leg"/>
    </visual>
    <visual>
      <origin xyz="0 -0.050 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.055" length="0.12"/></geometry>
      <material name="joint"/>
    </visual>
  </link>
  <joint name="RF_KFE" type="revolute">
    <parent link="RF_THIGH"/>
    <child link="RF_SHANK"/>
    <origin xyz="0 -0.100 -0.285" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.7" upper="0.1" effort="80" velocity="8.5"/>
  </joint>
  <link name="RF_SHANK">
    <inertial>
      <origin xyz="0.0000 0.0000 -0.1500" rpy="0 0 0"/>
      <mass value="0.55"/>
      <inertia ixx="0.005688" ixy="0" ixz="0" iyy="0.005688" iyz="0" izz="0.000147"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.175" rpy="0 0 0"/>
      <geometry><box size="0.04 0.04 0.35"/></geometry>
      <material name="leg"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.16" rpy="0 0 0"/>
      <geometry><box size="0.04 0.04 0.30"/></geometry>
    </collision>
  </link>
  <joint name="RF_shank_to_foot" type="fixed">
    <parent link="RF_SHANK"/>
    <child link="RF_FOOT"/>
    <origin xyz="0 0 -0.35" rpy="0 0 0"/>
  </joint>
  <link name="RF_FOOT">
    <inertial>
      <origin xyz="0.0000 0.0000 0.0000" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="0.000036" ixy="0" ixz="0" iyy="0.000036" iyz="0" izz="0.000036"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.03"/></geometry>
      <material name="foot"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.03"/></geometry>
    </collision>
  </link>
  <joint name="LH_HAA" type="revolute">
    <parent link="base"/>
    <child link="LH_HIP"/>
    <origin xyz="-0.300 0.100 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.72" upper="0.72" effort="80" velocity="8.5"/>
  </joint>
  <link name="LH_HIP">
    <inertial>
      <origin xyz="-0.0400 0.0400 0.0000" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.003600" ixy="0" ixz="0" iyy="0.003467" iyz="0" izz="0.003467"/>
    </inertial>
    <visual>
      <origin xyz="-0.030 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.06" length="0.10"/></geometry>
      <material name="joint"/>
    </visual>
  </link>
  <joint name="LH_HFE" type="revolute">
    <parent link="LH_HIP"/>
    <child link="LH_THIGH"/>
    <origin xyz="-0.060 0.085 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.2" upper="1.6" effort="80" velocity="8.5"/>
  </joint>
  <link name="LH_THIGH">
    <inertial>
      <origin xyz="0.0000 0.0500 -0.1200" rpy="0 0 0"/>
      <mass value="2.2"/>
      <inertia ixx="0.015551" ixy="0" ixz="0" iyy="0.015551" iyz="0" izz="0.001320"/>
    </inertial>
    <visual>
      <origin xyz="0 0.050 -0.1425" rpy="0 0 0"/>
      <geometry><box size="0.06 0.06 0.285"/></geometry>
      <material name="leg"/>
    </visual>
    <visual>
      <origin xyz="0 0.050 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.055" length="0.12"/></geometry>
      <material name="joint"/>
    </visual>
  </link>
  <joint name="LH_KFE" type="revolute">
    <parent link="LH_THIGH"/>
    <child link="LH_SHANK"/>
    <origin xyz="0 0.100 -0.285" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.1" upper="2.7" effort="80" velocity="8.5"/>
  </joint>
  <link name="LH_SHANK">
    <inertial>
      <origin xyz="0.0000 0.0000 -0.1500" rpy="0 0 0"/>
      <mass value="0.55"/>
      <inertia ixx="0.005688" ixy="0" ixz="0" iyy="0.005688" iyz="0" izz="0.000147"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.175" rpy="0 0 0"/>
      <geometry><box size="0.04 0.04 0.35"/></geometry>
      <material name="leg"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.16" rpy="0 0 0"/>
      <geometry><box size="0.04 0.04 0.30"/></geometry>
    </collision>
  </link>
  <joint name="LH_shank_to_foot" type="fixed">
    <parent link="LH_SHANK"/>
    <child link="LH_FOOT"/>
    <origin xyz="0 0 -0.35" rpy="0 0 0"/>
  </joint>
  <link name="LH_FOOT">
    <inertial>
      <origin xyz="0.0000 0.0000 0.0000" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="0.000036" ixy="0" ixz="0" iyy="0.000036" iyz="0" izz="0.000036"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.03"/></geometry>
      <material name="foot"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.03"/></geometry>
    </collision>
  </link>
  <joint name="RH_HAA" type="revolute">
    <parent link="base"/>
    <child link="RH_HIP"/>
    <origin xyz="-0.300 -0.100 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.72" upper="0.72" effort="80" velocity="8.5"/>
  </joint>
  <link name="RH_HIP">
    <inertial>
      <origin xyz="-0.0400 -0.0400 0.0000" rpy="0 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.003600" ixy="0" ixz="0" iyy="0.003467" iyz="0" izz="0.003467"/>
    </inertial>
    <visual>
      <origin xyz="-0.030 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><cylinder radius="0.06" length="0.10"/></geometry>
      <material name="joint"/>
    </visual>
  </link>
  <joint name="RH_HFE" type="revolute">
    <parent link="RH_HIP"/>
    <child link="RH_THIGH"/>
    <origin xyz="-0.060 -0.085 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.2" upper="1.6" effort="80" velocity="8.5"/>
  </joint>
  <link name="RH_THIGH">
    <inertial>
      <origin xyz="0.0000 -0.0500 -0.1200" rpy="0 0 0"/>
      <mass value="2.2"/>
      <inertia ixx="0.015551" ixy="0" ixz="0" iyy="0.015551" iyz="0" izz="0.001320"/>
    </inertial>
    <visual>
      <origin xyz="0 -0.050 -0.1425" rpy="0 0 0"/>
      <geometry><box size="0.06 0.06 0.285"/></geometry>
      <material name="leg"/>
    </visual>
    <visual>
      <origin xyz="0 -0.050 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.055" length="0.12"/></geometry>
      <material name="joint"/>
    </visual>
  </link>
  <joint name="RH_KFE" type="revolute">
    <parent link="RH_THIGH"/>
    <child link="RH_SHANK"/>
    <origin xyz="0 -0.100 -0.285" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.1" upper="2.7" effort="80" velocity="8.5"/>
  </joint>
  <link name="RH_SHANK">
    <inertial>
      <origin xyz="0.0000 0.0000 -0.1500" rpy="0 0 0"/>
      <mass value="0.55"/>
      <inertia ixx="0.005688" ixy="0" ixz="0" iyy="0.005688" iyz="0" izz="0.000147"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.175" rpy="0 0 0"/>
      <geometry><box size="0.04 0.04 0.35"/></geometry>
      <material name="leg"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.16" rpy="0 0 0"/>
      <geometry><box size="0.04 0.04 0.30"/></geometry>
    </collision>
  </link>
  <joint name="RH_shank_to_foot" type="fixed">
    <parent link="RH_SHANK"/>
    <child link="RH_FOOT"/>
    <origin xyz="0 0 -0.35" rpy="0 0 0"/>
  </joint>
  <link name="RH_FOOT">
    <inertial>
      <origin xyz="0.0000 0.0000 0.0000" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="0.000036" ixy="0" ixz="0" iyy="0.000036" iyz="0" izz="0.000036"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.03"/></geometry>
      <material name="foot"/>
    </visual>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.03"/></geometry>
    </collision>
  </link>
</robot>
