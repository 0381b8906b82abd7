<?xml version="1.0"?>
<!--
  hc20dt: Yaskawa Motoman HC20DT.
  Written for palletwin from published kinematic facts (see shared robots/kinematics.md §4); SI units, radians.
  Joint origins/axes as ROS-I motoman_hc20_support (Yaskawa-maintained); all link frames parallel to base_link at q = 0.
  base_link = mounting face (z up), L (J2) axis 0.380 m above it. tool0 = flange face centre, z out of the flange,
  0.200 m in front of the wrist centre; base_link to tool0 = modified-DH T06 * Rx(pi).
  Limits: HC20DT instructions HW1486129 as in the ROS-I package (S axis +-180 deg; the newer HC20DTP has +-210 deg).
  No inertials: total mass 140 kg is known, per-link masses/inertias are not published.
  Collision capsules: ESTIMATED bounding capsules of the vendor collision meshes (kinematics.md §7), conservative:
  each link's capsules hold its whole vendor collision mesh. link_4_r has three capsules, fitted by
  scripts/fit_capsules.py (mesh cut across x, one capsule per slab): 38 L instead of the 51 L of the single §7
  capsule, which ran diagonally from the elbow to the offset wrist housing with r 0.133 m. (An earlier two-capsule
  fit, 26 L, cut only the vertex set and left parts of the long faces up to 7 cm outside.)
-->
<robot name="hc20dt">

  <link name="base_link">
    <!-- no inertial: total mass 140 kg known, per-link not published -->
    <collision>
      <origin xyz="0 0 0.087" rpy="0 1.5708 0"/>
      <geometry>
        <capsule radius="0.179" length="0.176"/>
      </geometry>
    </collision>
  </link>

  <link name="link_1_s">
    <collision>
      <origin xyz="0 -0.043 -0.032" rpy="0 1.5708 1.5708"/>
      <geometry>
        <capsule radius="0.184" length="0.088"/>
      </geometry>
    </collision>
  </link>

  <link name="link_2_l">
    <collision>
      <origin xyz="-0.013 -0.256 0.398" rpy="0 0 0"/>
      <geometry>
        <capsule radius="0.171" length="0.796"/>
      </geometry>
    </collision>
  </link>

  <link name="link_3_u">
    <collision>
      <origin xyz="0.0265 -0.0475 -0.0005" rpy="0 1.6465 -2.7526"/>
      <geometry>
        <capsule radius="0.16" length="0.0661"/>
      </geometry>
    </collision>
  </link>

  <link name="link_4_r">
    <!-- three capsules (scripts/fit_capsules.py, three slabs cut across x at -0.664 and -0.124 m):
         the elbow end, the forearm tube to the offset wrist housing, the housing; 38 L instead of
         the 51 L of the single §7 capsule -->
    <collision>
      <origin xyz="-0.6979 -0.0064 -0.0005" rpy="0 1.4931 1.7230"/>
      <geometry>
        <capsule radius="0.102" length="0.0168"/>
      </geometry>
    </collision>
    <collision>
      <origin xyz="-0.4067 -0.0604 0.0005" rpy="0 1.5673 -0.2601"/>
      <geometry>
        <capsule radius="0.113" length="0.4727"/>
      </geometry>
    </collision>
    <collision>
      <origin xyz="-0.0630 -0.1245 0.0000" rpy="0 1.5708 0.0000"/>
      <geometry>
        <capsule radius="0.100" length="0.1211"/>
      </geometry>
    </collision>
  </link>

  <link name="link_5_b">
    <collision>
      <origin xyz="-0.004 -0.009 -0.002" rpy="0 0 0"/>
      <geometry>
        <capsule radius="0.127" length="0.018"/>
      </geometry>
    </collision>
  </link>

  <link name="link_6_t">
    <collision>
      <origin xyz="0.136 0 -0.0005" rpy="0 0 0"/>
      <geometry>
        <capsule radius="0.09" length="0.001"/>
      </geometry>
    </collision>
  </link>

  <link name="tool0"/>

  <link name="base"/>

  <joint name="joint_1_s" type="revolute">
    <parent link="base_link"/>
    <child link="link_1_s"/>
    <origin xyz="0 0 0.380" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" velocity="1.3962634015954636" effort="917.28"/>
  </joint>

  <joint name="joint_2_l" type="revolute">
    <parent link="link_1_s"/>
    <child link="link_2_l"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" velocity="1.3962634015954636" effort="1223.04"/>
  </joint>

  <joint name="joint_3_u" type="revolute">
    <parent link="link_2_l"/>
    <child link="link_3_u"/>
    <origin xyz="0 0 0.820" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-1.1693705988362009" upper="4.310963252425994" velocity="2.0943951023931953" effort="642.88"/>
  </joint>

  <joint name="joint_4_r" type="revolute">
    <parent link="link_3_u"/>
    <child link="link_4_r"/>
    <origin xyz="0.880 0 0" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-3.6651914291880923" upper="3.6651914291880923" velocity="2.2689280275926285" effort="368.48"/>
  </joint>

  <joint name="joint_5_b" type="revolute">
    <parent link="link_4_r"/>
    <child link="link_5_b"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" velocity="3.141592653589793" effort="141.12"/>
  </joint>

  <joint name="joint_6_t" type="revolute">
    <parent link="link_5_b"/>
    <child link="link_6_t"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-3.6651914291880923" upper="3.6651914291880923" velocity="3.141592653589793" effort="141.12"/>
  </joint>

  <!-- tool0: flange face centre, z out of the flange -->

  <joint name="joint_6_t-tool0" type="fixed">
    <parent link="link_6_t"/>
    <child link="tool0"/>
    <origin xyz="0.200 0 0" rpy="3.141592653589793 -1.5707963267948966 0"/>
  </joint>

  <!-- side frame: Yaskawa robot coordinates (on the S axis at L-axis height) -->

  <joint name="base_link-base" type="fixed">
    <parent link="base_link"/>
    <child link="base"/>
    <origin xyz="0 0 0.380" rpy="0 0 0"/>
  </joint>

</robot>
