<?xml version="1.0"?>
<!--
  Platform cart pushed by cartpush. Frame C (cart_link) is the cart's geometric
  centre on the axle of its two fixed wheels, so the cart is a unicycle about C
  exactly as the planners' models assume (p_c' = v_c h(theta_c)). Two swivel
  casters, front and rear on the centre line, carry the rest (diamond layout).
  The handle bar runs across the back at x = -L1 = -0.35 m; the grippers hold it
  symmetrically, L apart. Payloads (0, 5.1, 22.2 kg) are added by the simulation.
-->
<robot name="cart">
  <link name="cart_link">
    <inertial>
      <origin xyz="0 0 0.25"/>
      <mass value="15.0"/>
      <inertia ixx="0.3145" iyy="0.6145" izz="0.9250" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0.25"/>
      <geometry><box size="0.7 0.5 0.04"/></geometry>
    </collision>
    <visual>
      <origin xyz="0 0 0.25"/>
      <geometry><box size="0.7 0.5 0.04"/></geometry>
    </visual>
  </link>

  <link name="cart_handle">
    <inertial>
      <mass value="1.0"/>
      <inertia ixx="0.02089" iyy="0.0001125" izz="0.02089" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <collision>
      <origin rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.015" length="0.5"/></geometry>
    </collision>
  </link>
  <joint name="cart_handle_joint" type="fixed">
    <parent link="cart_link"/>
    <child link="cart_handle"/>
    <origin xyz="-0.35 0 0.74"/>
  </joint>
  <link name="cart_handle_post_left">
    <inertial>
      <mass value="0.5"/>
      <inertia ixx="0.01045" iyy="0.01045" izz="0.000075" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <collision><geometry><box size="0.03 0.03 0.5"/></geometry></collision>
  </link>
  <joint name="cart_handle_post_left_joint" type="fixed">
    <parent link="cart_link"/>
    <child link="cart_handle_post_left"/>
    <origin xyz="-0.35 0.24 0.5"/>
  </joint>
  <link name="cart_handle_post_right">
    <inertial>
      <mass value="0.5"/>
      <inertia ixx="0.01045" iyy="0.01045" izz="0.000075" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <collision><geometry><box size="0.03 0.03 0.5"/></geometry></collision>
  </link>
  <joint name="cart_handle_post_right_joint" type="fixed">
    <parent link="cart_link"/>
    <child link="cart_handle_post_right"/>
    <origin xyz="-0.35 -0.24 0.5"/>
  </joint>

  <link name="cart_left_wheel">
    <inertial>
      <mass value="1.0"/>
      <inertia ixx="0.000975" iyy="0.0018" izz="0.000975" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <collision>
      <origin rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.06" length="0.03"/></geometry>
    </collision>
  </link>
  <joint name="cart_left_wheel_joint" type="continuous">
    <parent link="cart_link"/>
    <child link="cart_left_wheel"/>
    <origin xyz="0 0.22 0"/>
    <axis xyz="0 1 0"/>
  </joint>
  <link name="cart_right_wheel">
    <inertial>
      <mass value="1.0"/>
      <inertia ixx="0.000975" iyy="0.0018" izz="0.000975" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <collision>
      <origin rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.06" length="0.03"/></geometry>
    </collision>
  </link>
  <joint name="cart_right_wheel_joint" type="continuous">
    <parent link="cart_link"/>
    <child link="cart_right_wheel"/>
    <origin xyz="0 -0.22 0"/>
    <axis xyz="0 1 0"/>
  </joint>

  <!-- Casters: a swivel about z, then the wheel; the wheel trails the swivel axis by 0.03 m. -->
  <link name="cart_front_swivel">
    <inertial>
      <mass value="0.2"/>
      <inertia ixx="0.0001" iyy="0.0001" izz="0.0001" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>
  <joint name="cart_front_swivel_joint" type="continuous">
    <parent link="cart_link"/>
    <child link="cart_front_swivel"/>
    <origin xyz="0.3 0 0.02"/>
    <axis xyz="0 0 1"/>
  </joint>
  <link name="cart_front_caster">
    <inertial>
      <mass value="0.3"/>
      <inertia ixx="0.00012" iyy="0.0002" izz="0.00012" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <collision>
      <origin rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.04" length="0.025"/></geometry>
    </collision>
  </link>
  <joint name="cart_front_caster_joint" type="continuous">
    <parent link="cart_front_swivel"/>
    <child link="cart_front_caster"/>
    <origin xyz="-0.03 0 -0.04"/>
    <axis xyz="0 1 0"/>
  </joint>
  <link name="cart_rear_swivel">
    <inertial>
      <mass value="0.2"/>
      <inertia ixx="0.0001" iyy="0.0001" izz="0.0001" ixy="0" ixz="0" iyz="0"/>
    </inertial>
  </link>
  <joint name="cart_rear_swivel_joint" type="continuous">
    <parent link="cart_link"/>
    <child link="cart_rear_swivel"/>
    <origin xyz="-0.3 0 0.02"/>
    <axis xyz="0 0 1"/>
  </joint>
  <link name="cart_rear_caster">
    <inertial>
      <mass value="0.3"/>
      <inertia ixx="0.00012" iyy="0.0002" izz="0.00012" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <collision>
      <origin rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.04" length="0.025"/></geometry>
    </collision>
  </link>
  <joint name="cart_rear_caster_joint" type="continuous">
    <parent link="cart_rear_swivel"/>
    <child link="cart_rear_caster"/>
    <origin xyz="-0.03 0 -0.04"/>
    <axis xyz="0 1 0"/>
  </joint>
</robot>
