<?xml version="1.0"?>
<!--
  cartpush dual-arm mobile robot (paper: "Hardware Platform").
  Differential-drive base, a vertical linear stage, two planar 3-DoF SCARA arms
  (six MIT-protocol motors) with grippers. Primitive geometry only, so that
  Pinocchio and MuJoCo load the same file.

  Frames (REP-103, x forward, z up):
    base_link  wheel-axle centre p_0 (unicycle reference point of the base)
    arm_base   Joint1 of the virtual two-link arm = origin of the base frame B,
               r_F = L2/2 = 0.1 m ahead of p_0 on the linear stage
  Arm joint zero: all links along +x of arm_base; joints rotate about +z.
  Motors: shoulder and elbow 18 N m peak (AK80-9 class), wrist 9 N m (AK60-6 class).
-->
<robot name="cartpush_robot">
  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0.1"/>
      <mass value="40.0"/>
      <inertia ixx="0.7417" iyy="1.8417" izz="2.1667" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0.1"/>
      <geometry><box size="0.7 0.4 0.25"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 0 0.1"/>
      <geometry><box size="0.7 0.4 0.25"/></geometry>
    </visual>
  </link>

  <link name="left_wheel">
    <inertial>
      <mass value="1.5"/>
      <inertia ixx="0.0026" iyy="0.0048" izz="0.0026" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <collision>
      <origin rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.08" length="0.04"/></geometry>
    </collision>
  </link>
  <joint name="left_wheel_joint" type="continuous">
    <parent link="base_link"/>
    <child link="left_wheel"/>
    <origin xyz="0 0.23 0"/>
    <axis xyz="0 1 0"/>
    <limit effort="40" velocity="20"/>
  </joint>

  <link name="right_wheel">
    <inertial>
      <mass value="1.5"/>
      <inertia ixx="0.0026" iyy="0.0048" izz="0.0026" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <collision>
      <origin rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.08" length="0.04"/></geometry>
    </collision>
  </link>
  <joint name="right_wheel_joint" type="continuous">
    <parent link="base_link"/>
    <child link="right_wheel"/>
    <origin xyz="0 -0.23 0"/>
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
    <origin xyz="0.28 0 -0.04"/>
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
    <origin xyz="-0.28 0 -0.04"/>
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
    <origin xyz="0.1 0 0.35"/>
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
      <origin xyz="0.15 0 0"/>
      <mass value="1.2"/>
      <inertia ixx="0.00072" iyy="0.00936" izz="0.00936" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <collision>
      <origin xyz="0.15 0 0"/>
      <geometry><box size="0.3 0.06 0.06"/></geometry>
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
      <origin xyz="0.15 0 0"/>
      <mass value="0.9"/>
      <inertia ixx="0.000375" iyy="0.006938" izz="0.006938" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <collision>
      <origin xyz="0.15 0 0"/>
      <geometry><box size="0.3 0.05 0.05"/></geometry>
    </collision>
  </link>
  <joint name="left_elbow" type="revolute">
    <parent link="left_link1"/>
    <child link="left_link2"/>
    <origin xyz="0.3 0 0"/>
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
    <origin xyz="0.3 0 0"/>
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
      <origin xyz="0.15 0 0"/>
      <mass value="1.2"/>
      <inertia ixx="0.00072" iyy="0.00936" izz="0.00936" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <collision>
      <origin xyz="0.15 0 0"/>
      <geometry><box size="0.3 0.06 0.06"/></geometry>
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
      <origin xyz="0.15 0 0"/>
      <mass value="0.9"/>
      <inertia ixx="0.000375" iyy="0.006938" izz="0.006938" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <collision>
      <origin xyz="0.15 0 0"/>
      <geometry><box size="0.3 0.05 0.05"/></geometry>
    </collision>
  </link>
  <joint name="right_elbow" type="revolute">
    <parent link="right_link1"/>
    <child link="right_link2"/>
    <origin xyz="0.3 0 0"/>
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
    <origin xyz="0.3 0 0"/>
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
