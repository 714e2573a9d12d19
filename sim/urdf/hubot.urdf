<?xml version="1.0"?>
<!-- Hubot: a child-sized partner robot. Mobile base with two driven wheels, body,
     pan-tilt head with a camera, two 4-DOF arms with 1-DOF grippers.
     Frames: x forward, y left, z up; base_link origin on the floor under the body centre.
     Joint names and limits agree with common/joints.py (tests/test_joints_urdf.py checks).
     The left arm mirrors the right through the x-z plane: each left joint axis is the right
     one reflected (y -> -y) and negated, since a reflection reverses the sense of rotation,
     so equal joint angles give mirror-image poses. -->
<robot name="hubot">
  <material name="white"><color rgba="0.9 0.9 0.92 1"/></material>
  <material name="grey"><color rgba="0.4 0.4 0.45 1"/></material>
  <material name="dark"><color rgba="0.15 0.15 0.18 1"/></material>
  <material name="orange"><color rgba="1.0 0.55 0.1 1"/></material>
  <link name="base_link">
    <inertial><mass value="8.0"/><origin xyz="0 0 0"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial>
    <visual><origin xyz="0 0 0.15" rpy="0 0 0"/><geometry><cylinder radius="0.2" length="0.2"/></geometry><material name="grey"/></visual>
    <collision><origin xyz="0 0 0.15" rpy="0 0 0"/><geometry><cylinder radius="0.2" length="0.2"/></geometry></collision>
  </link>
  <link name="r_wheel">
    <inertial><mass value="0.5"/><origin xyz="0 0 0"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.04"/></geometry><material name="dark"/></visual>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.04"/></geometry></collision>
  </link>
  <joint name="r_wheel_joint" type="continuous"><parent link="base_link"/><child link="r_wheel"/><origin xyz="0 -0.17 0.06" rpy="-1.5708 0 0"/><axis xyz="0 0 1"/><limit effort="10" velocity="10"/></joint>
  <link name="l_wheel">
    <inertial><mass value="0.5"/><origin xyz="0 0 0"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.04"/></geometry><material name="dark"/></visual>
    <collision><origin xyz="0 0 0" rpy="0 0 0"/><geometry><cylinder radius="0.06" length="0.04"/></geometry></collision>
  </link>
  <joint name="l_wheel_joint" type="continuous"><parent link="base_link"/><child link="l_wheel"/><origin xyz="0 0.17 0.06" rpy="-1.5708 0 0"/><axis xyz="0 0 1"/><limit effort="10" velocity="10"/></joint>
  <link name="torso">
    <inertial><mass value="4.0"/><origin xyz="0 0 0"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial>
    <visual><origin xyz="0 0 0.20"/><geometry><box size="0.22 0.3 0.4"/></geometry><material name="white"/></visual>
    <collision><origin xyz="0 0 0.20"/><geometry><box size="0.22 0.3 0.4"/></geometry></collision>
  </link>
  <joint name="torso_joint" type="fixed"><parent link="base_link"/><child link="torso"/><origin xyz="0 0 0.25" rpy="0 0 0"/></joint>
  <link name="head_pan_link">
    <inertial><mass value="0.2"/><origin xyz="0 0 0"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial>
    <visual><origin xyz="0 0 0.04" rpy="0 0 0"/><geometry><cylinder radius="0.03" length="0.08"/></geometry><material name="grey"/></visual>
    <collision><origin xyz="0 0 0.04" rpy="0 0 0"/><geometry><cylinder radius="0.03" length="0.08"/></geometry></collision>
  </link>
  <joint name="head_pan" type="revolute">
    <parent link="torso"/><child link="head_pan_link"/>
    <origin xyz="0 0 0.40" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-1.2" upper="1.2" effort="5.0" velocity="2.0"/>
    <dynamics damping="0.05"/>
  </joint>
  <link name="head_tilt_link">
    <inertial><mass value="1.0"/><origin xyz="0 0 0"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial>
    <visual><origin xyz="0 0 0.08"/><geometry><sphere radius="0.09"/></geometry><material name="white"/></visual>
    <collision><origin xyz="0 0 0.08"/><geometry><sphere radius="0.09"/></geometry></collision>
  </link>
  <joint name="head_tilt" type="revolute">
    <parent link="head_pan_link"/><child link="head_tilt_link"/>
    <origin xyz="0 0 0.08" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="-0.5" upper="0.6" effort="5.0" velocity="2.0"/>
    <dynamics damping="0.05"/>
  </joint>
  <link name="camera_link">
    <inertial><mass value="0.05"/><origin xyz="0 0 0"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial>
    <visual><origin xyz="0 0 0" rpy="0 1.5708 0"/><geometry><cylinder radius="0.02" length="0.02"/></geometry><material name="dark"/></visual>
    
  </link>
  <joint name="camera_joint" type="fixed"><parent link="head_tilt_link"/><child link="camera_link"/><origin xyz="0.09 0 0.09" rpy="0 0 0"/></joint>
  <link name="r_shoulder_link">
    <inertial><mass value="0.1"/><origin xyz="0 0 0"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial>
    <visual><origin xyz="0 0 0"/><geometry><sphere radius="0.045"/></geometry><material name="orange"/></visual>
    <collision><origin xyz="0 0 0"/><geometry><sphere radius="0.045"/></geometry></collision>
  </link>
  <joint name="r_shoulder_pitch" type="revolute">
    <parent link="torso"/><child link="r_shoulder_link"/>
    <origin xyz="0 -0.19 0.37" rpy="0 0 0"/><axis xyz="0 -1 0"/>
    <limit lower="-0.8" upper="3.0" effort="5.0" velocity="2.5"/>
    <dynamics damping="0.05"/>
  </joint>
  <link name="r_shoulder_roll_link">
    <inertial><mass value="0.05"/><origin xyz="0 0 0"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial>
    
    
  </link>
  <joint name="r_shoulder_roll" type="revolute">
    <parent link="r_shoulder_link"/><child link="r_shoulder_roll_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="-1 0 0"/>
    <limit lower="-0.3" upper="2.5" effort="5.0" velocity="2.5"/>
    <dynamics damping="0.05"/>
  </joint>
  <link name="r_upper_arm">
    <inertial><mass value="0.4"/><origin xyz="0 0 0"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial>
    <visual><origin xyz="0 0 -0.09" rpy="0 0 0"/><geometry><cylinder radius="0.03" length="0.16"/></geometry><material name="white"/></visual>
    <collision><origin xyz="0 0 -0.09" rpy="0 0 0"/><geometry><cylinder radius="0.03" length="0.16"/></geometry></collision>
  </link>
  <joint name="r_upper_arm_yaw" type="revolute">
    <parent link="r_shoulder_roll_link"/><child link="r_upper_arm"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-1.5" upper="1.5" effort="5.0" velocity="3.0"/>
    <dynamics damping="0.05"/>
  </joint>
  <link name="r_forearm">
    <inertial><mass value="0.3"/><origin xyz="0 0 0"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial>
    <visual><origin xyz="0 0 -0.095" rpy="0 0 0"/><geometry><cylinder radius="0.027" length="0.17"/></geometry><material name="white"/></visual>
    <collision><origin xyz="0 0 -0.095" rpy="0 0 0"/><geometry><cylinder radius="0.027" length="0.17"/></geometry></collision>
  </link>
  <joint name="r_elbow" type="revolute">
    <parent link="r_upper_arm"/><child link="r_forearm"/>
    <origin xyz="0 0 -0.18" rpy="0 0 0"/><axis xyz="0 -1 0"/>
    <limit lower="0.0" upper="2.4" effort="5.0" velocity="3.0"/>
    <dynamics damping="0.05"/>
  </joint>
  <link name="r_hand">
    <inertial><mass value="0.1"/><origin xyz="0 0 0"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial>
    <visual><origin xyz="0 0 0"/><geometry><sphere radius="0.03"/></geometry><material name="orange"/></visual>
    <collision><origin xyz="0 0 0"/><geometry><sphere radius="0.03"/></geometry></collision>
  </link>
  <joint name="r_hand_joint" type="fixed"><parent link="r_forearm"/><child link="r_hand"/><origin xyz="0 0 -0.20" rpy="0 0 0"/></joint>
  <link name="r_finger">
    <inertial><mass value="0.03"/><origin xyz="0 0 0"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial>
    <visual><origin xyz="0 0 -0.025"/><geometry><box size="0.01 0.02 0.05"/></geometry><material name="grey"/></visual>
    <collision><origin xyz="0 0 -0.025"/><geometry><box size="0.01 0.02 0.05"/></geometry></collision>
  </link>
  <joint name="r_gripper" type="revolute">
    <parent link="r_hand"/><child link="r_finger"/>
    <origin xyz="0.03 0 0" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="0.0" upper="0.8" effort="5.0" velocity="2.0"/>
    <dynamics damping="0.05"/>
  </joint>
  <link name="l_shoulder_link">
    <inertial><mass value="0.1"/><origin xyz="0 0 0"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial>
    <visual><origin xyz="0 0 0"/><geometry><sphere radius="0.045"/></geometry><material name="orange"/></visual>
    <collision><origin xyz="0 0 0"/><geometry><sphere radius="0.045"/></geometry></collision>
  </link>
  <joint name="l_shoulder_pitch" type="revolute">
    <parent link="torso"/><child link="l_shoulder_link"/>
    <origin xyz="0 0.19 0.37" rpy="0 0 0"/><axis xyz="0 -1 0"/>
    <limit lower="-0.8" upper="3.0" effort="5.0" velocity="2.5"/>
    <dynamics damping="0.05"/>
  </joint>
  <link name="l_shoulder_roll_link">
    <inertial><mass value="0.05"/><origin xyz="0 0 0"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial>
    
    
  </link>
  <joint name="l_shoulder_roll" type="revolute">
    <parent link="l_shoulder_link"/><child link="l_shoulder_roll_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="1 0 0"/>
    <limit lower="-0.3" upper="2.5" effort="5.0" velocity="2.5"/>
    <dynamics damping="0.05"/>
  </joint>
  <link name="l_upper_arm">
    <inertial><mass value="0.4"/><origin xyz="0 0 0"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial>
    <visual><origin xyz="0 0 -0.09" rpy="0 0 0"/><geometry><cylinder radius="0.03" length="0.16"/></geometry><material name="white"/></visual>
    <collision><origin xyz="0 0 -0.09" rpy="0 0 0"/><geometry><cylinder radius="0.03" length="0.16"/></geometry></collision>
  </link>
  <joint name="l_upper_arm_yaw" type="revolute">
    <parent link="l_shoulder_roll_link"/><child link="l_upper_arm"/>
    <origin xyz="0 0 0" rpy="0 0 0"/><axis xyz="0 0 -1"/>
    <limit lower="-1.5" upper="1.5" effort="5.0" velocity="3.0"/>
    <dynamics damping="0.05"/>
  </joint>
  <link name="l_forearm">
    <inertial><mass value="0.3"/><origin xyz="0 0 0"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial>
    <visual><origin xyz="0 0 -0.095" rpy="0 0 0"/><geometry><cylinder radius="0.027" length="0.17"/></geometry><material name="white"/></visual>
    <collision><origin xyz="0 0 -0.095" rpy="0 0 0"/><geometry><cylinder radius="0.027" length="0.17"/></geometry></collision>
  </link>
  <joint name="l_elbow" type="revolute">
    <parent link="l_upper_arm"/><child link="l_forearm"/>
    <origin xyz="0 0 -0.18" rpy="0 0 0"/><axis xyz="0 -1 0"/>
    <limit lower="0.0" upper="2.4" effort="5.0" velocity="3.0"/>
    <dynamics damping="0.05"/>
  </joint>
  <link name="l_hand">
    <inertial><mass value="0.1"/><origin xyz="0 0 0"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial>
    <visual><origin xyz="0 0 0"/><geometry><sphere radius="0.03"/></geometry><material name="orange"/></visual>
    <collision><origin xyz="0 0 0"/><geometry><sphere radius="0.03"/></geometry></collision>
  </link>
  <joint name="l_hand_joint" type="fixed"><parent link="l_forearm"/><child link="l_hand"/><origin xyz="0 0 -0.20" rpy="0 0 0"/></joint>
  <link name="l_finger">
    <inertial><mass value="0.03"/><origin xyz="0 0 0"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial>
    <visual><origin xyz="0 0 -0.025"/><geometry><box size="0.01 0.02 0.05"/></geometry><material name="grey"/></visual>
    <collision><origin xyz="0 0 -0.025"/><geometry><box size="0.01 0.02 0.05"/></geometry></collision>
  </link>
  <joint name="l_gripper" type="revolute">
    <parent link="l_hand"/><child link="l_finger"/>
    <origin xyz="0.03 0 0" rpy="0 0 0"/><axis xyz="0 1 0"/>
    <limit lower="0.0" upper="0.8" effort="5.0" velocity="2.0"/>
    <dynamics damping="0.05"/>
  </joint>
</robot>
