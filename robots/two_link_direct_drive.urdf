<?xml version="1.0"?>
<!--
  The two-link direct-drive arm of the paper's example (Section 6, Appendix, Table 1).
  See README.md in this folder for the source of every number and the conventions:
  - the arm moves in the vertical y-z plane of the world; both joint axes are +x (horizontal);
  - at q = 0 both links hang straight down (-z); a positive q_i turns about +x (right-hand rule),
    swinging the links towards +y: the tip is at
    (y, z) = (l1 sin q1 + l2 sin(q1 + q2), -l1 cos q1 - l2 cos(q1 + q2)) relative to joint1;
  - each link frame sits on its joint; its centre of mass is lc_i down the link (-z of the link);
  - ixx is the Table 1 inertia about the centre of mass for rotation about the joint axis; iyy is
    the same (the other transverse axis of a slender link), izz a small value along the link; only
    ixx enters the planar dynamics.
  Friction: <dynamics damping> = b_i [N m s/rad], <dynamics friction> = f_Ci [N m] (Appendix).
  Torque limits: <limit effort> = 45 and 4 N m (Section 6).
-->
<robot name="two_link_direct_drive">
  <material name="grey">
    <color rgba="0.35 0.35 0.38 1.0"/>
  </material>
  <material name="blue">
    <color rgba="0.15 0.35 0.75 1.0"/>
  </material>
  <material name="orange">
    <color rgba="0.95 0.55 0.10 1.0"/>
  </material>
  <material name="black">
    <color rgba="0.08 0.08 0.08 1.0"/>
  </material>
  <material name="red">
    <color rgba="0.80 0.10 0.10 1.0"/>
  </material>

  <link name="world"/>

  <!-- A pedestal standing on the floor behind the arm; joint1 is 1.0 m above the floor, so the
       hanging arm (0.9 m) clears the floor. Massless: it does not move. -->
  <link name="base_link">
    <!-- the column stands behind the plane of motion (x = -0.16), so the arm swings in front
         of it and is never hidden inside it; a shaft along +x carries joint1 -->
    <visual>
      <origin xyz="-0.16 0 0.5" rpy="0 0 0"/>
      <geometry>
        <box size="0.12 0.12 1.0"/>
      </geometry>
      <material name="grey"/>
    </visual>
    <visual>
      <origin xyz="-0.07 0 1.0" rpy="0 1.5707963267948966 0"/>
      <geometry>
        <cylinder radius="0.02" length="0.14"/>
      </geometry>
      <material name="grey"/>
    </visual>
    <visual>
      <origin xyz="-0.16 0 0.02" rpy="0 0 0"/>
      <geometry>
        <box size="0.4 0.4 0.04"/>
      </geometry>
      <material name="grey"/>
    </visual>
  </link>

  <joint name="world_joint" type="fixed">
    <parent link="world"/>
    <child link="base_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>

  <link name="link1">
    <inertial>
      <origin xyz="0 0 -0.091" rpy="0 0 0"/>
      <mass value="23.90"/>
      <inertia ixx="1.27" ixy="0" ixz="0" iyy="1.27" iyz="0" izz="0.01"/>
    </inertial>
    <!-- joint1 hub: a cylinder along the joint axis (+x) -->
    <visual>
      <origin xyz="0 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry>
        <cylinder radius="0.06" length="0.08"/>
      </geometry>
      <material name="black"/>
    </visual>
    <visual>
      <origin xyz="0 0 -0.225" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.025" length="0.45"/>
      </geometry>
      <material name="blue"/>
    </visual>
    <visual>
      <origin xyz="0 0 -0.091" rpy="0 0 0"/>
      <geometry>
        <sphere radius="0.035"/>
      </geometry>
      <material name="red"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.225" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.025" length="0.45"/>
      </geometry>
    </collision>
  </link>

  <joint name="joint1" type="revolute">
    <parent link="base_link"/>
    <child link="link1"/>
    <origin xyz="0 0 1.0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="45" velocity="10"/>
    <dynamics damping="2.288" friction="7.5"/>
  </joint>

  <link name="link2">
    <inertial>
      <origin xyz="0 0 -0.048" rpy="0 0 0"/>
      <mass value="3.88"/>
      <inertia ixx="0.09" ixy="0" ixz="0" iyy="0.09" iyz="0" izz="0.001"/>
    </inertial>
    <!-- joint2 hub: a sphere at the elbow -->
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <sphere radius="0.04"/>
      </geometry>
      <material name="black"/>
    </visual>
    <visual>
      <origin xyz="0 0 -0.225" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.018" length="0.45"/>
      </geometry>
      <material name="orange"/>
    </visual>
    <visual>
      <origin xyz="0 0 -0.048" rpy="0 0 0"/>
      <geometry>
        <sphere radius="0.025"/>
      </geometry>
      <material name="red"/>
    </visual>
    <collision>
      <origin xyz="0 0 -0.225" rpy="0 0 0"/>
      <geometry>
        <cylinder radius="0.018" length="0.45"/>
      </geometry>
    </collision>
  </link>

  <joint name="joint2" type="revolute">
    <parent link="link1"/>
    <child link="link2"/>
    <origin xyz="0 0 -0.45" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" effort="4" velocity="10"/>
    <dynamics damping="0.175" friction="1.7"/>
  </joint>

  <!-- The tip of link 2 (a massless frame for plotting end-effector paths). -->
  <link name="tool">
    <visual>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry>
        <sphere radius="0.025"/>
      </geometry>
      <material name="black"/>
    </visual>
  </link>

  <joint name="tool_joint" type="fixed">
    <parent link="link2"/>
    <child link="tool"/>
    <origin xyz="0 0 -0.45" rpy="0 0 0"/>
  </joint>
</robot>
