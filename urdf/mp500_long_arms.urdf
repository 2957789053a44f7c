<?xml version="1.0"?>
<!--
  A dual-arm robot on another base, for the `mp500-long-arms` profile: the arms and the lift
  of urdf/cartpush_robot.urdf with longer links (0.35 m upper arm and forearm instead of 0.3 m),
  on a differential-drive base of the Neobotix MP-500's footprint (public datasheet, "Mechanical
  Properties": overall length 823 mm, drive axle 296 mm behind the front end and 527 mm ahead of
  the tail, maximum width 592 mm, drive wheels 260 mm in diameter). The base's mass (80 kg) and
  its caster layout are estimates, not the datasheet's. Primitive geometry only, so that
  Pinocchio and MuJoCo load the same file.

  Frames (REP-103, x forward, z up): base_link at the drive axle's midpoint p_0; arm_base
  (Joint1) 0.1 m ahead of it on the lift, at the same heights as the paper robot's
  (0.48 .. 0.98 m above the floor).
-->
<robot name="mp500_long_arms">
  <link name="base_link">
    <inertial>
      <origin xyz="-0.1155 0 0.1"/>
      <mass value="80.0"/>
      <inertia ixx="2.7530" iyy="4.9319" izz="6.8518" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <collision>
      <origin xyz="-0.1155 0 0.1"/>
      <geometry><box size="0.823 0.592 0.25"/></geometry>
    </collision>
    <visual>
      <origin xyz="-0.1155 0 0.1"/>
      <geometry><box size="0.823 0.592 0.25"/></geometry>
    </visual>
  </link>

  <link name="left_wheel">
    <inertial>
      <mass value="1.5"/>
      <inertia ixx="0.0072" iyy="0.0127" izz="0.0072" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <collision>
      <origin rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.13" length="0.085"/></geometry>
    </collision>
  </link>
  <joint name="left_wheel_joint" type="continuous">
    <parent link="base_link"/>
    <child link="left_wheel"/>
    <origin xyz="0 0.25 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="40" velocity="20"/>
  </joint>

  <link name="right_wheel">
    <inertial>
      <mass value="1.5"/>
      <inertia ixx="0.0072" iyy="0.0127" izz="0.0072" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <collision>
      <origin rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.13" length="0.085"/></geometry>
    </collision>
  </link>
  <joint name="right_wheel_joint" type="continuous">
    <parent link="base_link"/>
    <child link="right_wheel"/>
    <origin xyz="0 -0.25 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="40" velocity="20"/>
  </joint>

  <!-- Ball casters, front and rear, on the floor (z = -0.08 from the axle). -->
  <link name="front_caster">
    <inertial>
      <mass value="0.3"/>
      <inertia ixx="0.000192" iyy="0.000192" izz="0.000192" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <collision><geometry><sphere radius="0.04"/></geometry></collision>
  </link>
  <joint name="front_caster_joint" type="fixed">
    <parent link="base_link"/>
    <child link="front_caster"/>
    <origin xyz="0.2 0 -0.09"/>
  </joint>
  <link name="rear_caster">
    <inertial>
      <mass value="0.3"/>
      <inertia ixx="0.000192" iyy="0.000192" izz="0.000192" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <collision><geometry><sphere radius="0.04"/></geometry></collision>
  </link>
  <joint name="rear_caster_joint" type="fixed">
    <parent link="base_link"/>
    <child link="rear_caster"/>
    <origin xyz="-0.45 0 -0.09"/>
  </joint>

  <!-- Vertical linear stage carrying both arms; adapts to the cart's handle height. -->
  <link name="lift_link">
    <inertial>
      <mass value="4.0"/>
      <inertia ixx="0.0444" iyy="0.0060" izz="0.0480" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <collision><geometry><box size="0.12 0.36 0.06"/></geometry></collision>
  </link>
  <joint name="lift" type="prismatic">
    <parent link="base_link"/>
    <child link="lift_link"/>
    <origin xyz="0.1 0 0.3"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.0" upper="0.5" effort="300" velocity="0.1"/>
  </joint>

  <link name="arm_base"/>
  <joint name="arm_base_joint" type="fixed">
    <parent link="lift_link"/>
    <child link="arm_base"/>
    <origin xyz="0 0 0.05"/>
  </joint>

  <!-- Left SCARA arm: shoulder 0.15 m to the left of Joint1. -->
  <link name="left_link1">
    <inertial>
      <origin xyz="0.175 0 0"/>
      <mass value="1.3"/>
      <inertia ixx="0.00078" iyy="0.01366" izz="0.01366" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <collision>
      <origin xyz="0.175 0 0"/>
      <geometry><box size="0.35 0.06 0.06"/></geometry>
    </collision>
  </link>
  <joint name="left_shoulder" type="revolute">
    <parent link="arm_base"/>
    <child link="left_link1"/>
    <origin xyz="0 0.15 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.6" upper="2.6" effort="18" velocity="8"/>
    <dynamics damping="0.05" friction="0.1"/>
  </joint>
  <link name="left_link2">
    <inertial>
      <origin xyz="0.175 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.000417" iyy="0.01042" izz="0.01042" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <collision>
      <origin xyz="0.175 0 0"/>
      <geometry><box size="0.35 0.05 0.05"/></geometry>
    </collision>
  </link>
  <joint name="left_elbow" type="revolute">
    <parent link="left_link1"/>
    <child link="left_link2"/>
    <origin xyz="0.35 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.6" upper="2.6" effort="18" velocity="8"/>
    <dynamics damping="0.05" friction="0.1"/>
  </joint>
  <link name="left_link3">
    <inertial>
      <origin xyz="0.04 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.000208" iyy="0.000371" izz="0.000371" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <collision>
      <origin xyz="0.04 0 0"/>
      <geometry><box size="0.08 0.05 0.05"/></geometry>
    </collision>
  </link>
  <joint name="left_wrist" type="revolute">
    <parent link="left_link2"/>
    <child link="left_link3"/>
    <origin xyz="0.35 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.6" upper="2.6" effort="9" velocity="8"/>
    <dynamics damping="0.02" friction="0.05"/>
  </joint>
  <link name="left_gripper">
    <inertial>
      <mass value="0.3"/>
      <inertia ixx="0.0001" iyy="0.0001" izz="0.0001" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>
  <joint name="left_gripper_joint" type="fixed">
    <parent link="left_link3"/>
    <child link="left_gripper"/>
    <origin xyz="0.08 0 0"/>
  </joint>

  <!-- Right SCARA arm: mirror of the left, 0.15 m to the right of Joint1. -->
  <link name="right_link1">
    <inertial>
      <origin xyz="0.175 0 0"/>
      <mass value="1.3"/>
      <inertia ixx="0.00078" iyy="0.01366" izz="0.01366" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <collision>
      <origin xyz="0.175 0 0"/>
      <geometry><box size="0.35 0.06 0.06"/></geometry>
    </collision>
  </link>
  <joint name="right_shoulder" type="revolute">
    <parent link="arm_base"/>
    <child link="right_link1"/>
    <origin xyz="0 -0.15 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.6" upper="2.6" effort="18" velocity="8"/>
    <dynamics damping="0.05" friction="0.1"/>
  </joint>
  <link name="right_link2">
    <inertial>
      <origin xyz="0.175 0 0"/>
      <mass value="1.0"/>
      <inertia ixx="0.000417" iyy="0.01042" izz="0.01042" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <collision>
      <origin xyz="0.175 0 0"/>
      <geometry><box size="0.35 0.05 0.05"/></geometry>
    </collision>
  </link>
  <joint name="right_elbow" type="revolute">
    <parent link="right_link1"/>
    <child link="right_link2"/>
    <origin xyz="0.35 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.6" upper="2.6" effort="18" velocity="8"/>
    <dynamics damping="0.05" friction="0.1"/>
  </joint>
  <link name="right_link3">
    <inertial>
      <origin xyz="0.04 0 0"/>
      <mass value="0.5"/>
      <inertia ixx="0.000208" iyy="0.000371" izz="0.000371" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <collision>
      <origin xyz="0.04 0 0"/>
      <geometry><box size="0.08 0.05 0.05"/></geometry>
    </collision>
  </link>
  <joint name="right_wrist" type="revolute">
    <parent link="right_link2"/>
    <child link="right_link3"/>
    <origin xyz="0.35 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.6" upper="2.6" effort="9" velocity="8"/>
    <dynamics damping="0.02" friction="0.05"/>
  </joint>
  <link name="right_gripper">
    <inertial>
      <mass value="0.3"/>
      <inertia ixx="0.0001" iyy="0.0001" izz="0.0001" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>
  <joint name="right_gripper_joint" type="fixed">
    <parent link="right_link3"/>
    <child link="right_gripper"/>
    <origin xyz="0.08 0 0"/>
  </joint>
</robot>
