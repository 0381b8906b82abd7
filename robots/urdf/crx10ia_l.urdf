<?xml version="1.0"?>
<!--
  crx10ia_l: FANUC CRX-10iA/L.
  Written for palletwin from published kinematic facts (see shared robots/kinematics.md §2); SI units, radians.
  Joint origins/axes as FANUC's fanuc_description macro (all link frames parallel to base_link at q = 0).
  base_link = mounting face (z up), J2 axis 0.245 m above it. tool0 = FANUC faceplate frame (fanuc_flange):
  flange face centre, z out of the flange; base_link to tool0 = modified-DH T06 * Rx(pi).
  J1/J3 position limits as published by FANUC for this model (not cross-checked against a datasheet).
  Inertials: FANUC's URDF (fanuc_description v2.1.1).
  Collision capsules: ESTIMATED bounding capsules of the vendor collision meshes (kinematics.md §7), conservative.
-->
<robot name="crx10ia_l">

  <link name="base_link">
    <inertial>
      <origin xyz="-0.01099 0.00068 0.06387" rpy="0 0 0"/>
      <mass value="4.517"/>
      <inertia ixx="0.012030117" ixy="-0.000225344" ixz="0.001122373" iyy="0.016142165" iyz="-0.000086473" izz="0.019880412"/>
    </inertial>
    <collision>
      <origin xyz="-0.008 0 0.023" rpy="0 1.5708 0"/>
      <geometry>
        <capsule radius="0.097" length="0.038"/>
      </geometry>
    </collision>
  </link>

  <link name="J1_link">
    <inertial>
      <origin xyz="-0.00058 -0.04577 -0.03713" rpy="0 0 0"/>
      <mass value="10.673"/>
      <inertia ixx="0.107483279" ixy="-0.003187604" ixz="0.001474912" iyy="0.066223333" iyz="-0.019080999" izz="0.07617368"/>
    </inertial>
    <collision>
      <origin xyz="0 -0.029 -0.0345" rpy="0 0.1152 -1.5708"/>
      <geometry>
        <capsule radius="0.116" length="0.1218"/>
      </geometry>
    </collision>
  </link>

  <link name="J2_link">
    <inertial>
      <origin xyz="-0.00005 -0.18506 0.33295" rpy="0 0 0"/>
      <mass value="11.472"/>
      <inertia ixx="1.254548468" ixy="-0.000000339" ixz="-0.000116455" iyy="1.22471305" iyz="0.072788114" izz="0.062673661"/>
    </inertial>
    <collision>
      <origin xyz="-0.0005 -0.188 0.3525" rpy="0 0.0509 1.5986"/>
      <geometry>
        <capsule radius="0.117" length="0.7079"/>
      </geometry>
    </collision>
  </link>

  <link name="J3_link">
    <inertial>
      <origin xyz="0.0352 -0.01088 0.00006" rpy="0 0 0"/>
      <mass value="4.162"/>
      <inertia ixx="0.007588888" ixy="0.001725574" ixz="-0.000011685" iyy="0.019835773" iyz="0.000026918" izz="0.018316462"/>
    </inertial>
    <collision>
      <origin xyz="0.0515 -0.019 -0.003" rpy="0 1.5168 3.1416"/>
      <geometry>
        <capsule radius="0.086" length="0.1112"/>
      </geometry>
    </collision>
  </link>

  <link name="J4_link">
    <inertial>
      <origin xyz="0.3726 -0.00262 -0.00013" rpy="0 0 0"/>
      <mass value="3.969"/>
      <inertia ixx="0.004604385" ixy="-0.003895767" ixz="0.000048747" iyy="0.080457951" iyz="0.000002764" izz="0.08116905"/>
    </inertial>
    <collision>
      <origin xyz="0.365 -0.011 0" rpy="0 1.5708 0"/>
      <geometry>
        <capsule radius="0.069" length="0.368"/>
      </geometry>
    </collision>
  </link>

  <link name="J5_link">
    <inertial>
      <origin xyz="0.0225 -0.11714 0.0013" rpy="0 0 0"/>
      <mass value="2.509"/>
      <inertia ixx="0.006138756" ixy="-0.001800644" ixz="-0.000021155" iyy="0.004453218" iyz="-0.000288577" izz="0.00771992"/>
    </inertial>
    <collision>
      <origin xyz="0.02 -0.1355 0.0005" rpy="0 1.5503 -0.4453"/>
      <geometry>
        <capsule radius="0.076" length="0.0488"/>
      </geometry>
    </collision>
  </link>

  <link name="J6_link">
    <inertial>
      <origin xyz="0.11455 0.00041 0.0001" rpy="0 0 0"/>
      <mass value="1.305"/>
      <inertia ixx="0.001477627" ixy="0.000009863" ixz="0.000000933" iyy="0.001399425" iyz="0.000000404" izz="0.001451937"/>
    </inertial>
    <collision>
      <origin xyz="0.126 0.004 0" rpy="0 1.5708 1.5708"/>
      <geometry>
        <capsule radius="0.052" length="0.014"/>
      </geometry>
    </collision>
  </link>

  <link name="tool0"/>

  <link name="flange"/>

  <link name="wbase"/>

  <joint name="J1" type="revolute">
    <parent link="base_link"/>
    <child link="J1_link"/>
    <origin xyz="0 0 0.245" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.139847324337799" upper="3.139847324337799" velocity="2.0943951023931953" effort="400"/>
  </joint>

  <joint name="J2" type="revolute">
    <parent link="J1_link"/>
    <child link="J2_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 1 0"/>
    <limit lower="-3.139847324337799" upper="3.139847324337799" velocity="2.0943951023931953" effort="400"/>
  </joint>

  <joint name="J3" type="revolute">
    <parent link="J2_link"/>
    <child link="J3_link"/>
    <origin xyz="0 0 0.710" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-4.71238898038469" upper="4.71238898038469" velocity="3.141592653589793" effort="200"/>
  </joint>

  <joint name="J4" type="revolute">
    <parent link="J3_link"/>
    <child link="J4_link"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-3.3161255787892263" upper="3.3161255787892263" velocity="3.141592653589793" effort="60"/>
  </joint>

  <joint name="J5" type="revolute">
    <parent link="J4_link"/>
    <child link="J5_link"/>
    <origin xyz="0.540 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-3.139847324337799" upper="3.139847324337799" velocity="3.141592653589793" effort="60"/>
  </joint>

  <joint name="J6" type="revolute">
    <parent link="J5_link"/>
    <child link="J6_link"/>
    <origin xyz="0 -0.150 0" rpy="0 0 0"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-3.9269908169872414" upper="3.9269908169872414" velocity="3.141592653589793" effort="60"/>
  </joint>

  <!-- tool0 = FANUC fanuc_flange: flange face centre, z out of the flange -->

  <joint name="J6-tool0" type="fixed">
    <parent link="J6_link"/>
    <child link="tool0"/>
    <origin xyz="0.160 0 0" rpy="3.141592653589793 -1.5707963267948966 0"/>
  </joint>

  <!-- side frames: ROS-I flange (x out of the flange, = FANUC ee_link) and FANUC world frame wbase (J1 axis at J2 height) -->

  <joint name="J6-flange" type="fixed">
    <parent link="J6_link"/>
    <child link="flange"/>
    <origin xyz="0.160 0 0" rpy="0 0 0"/>
  </joint>

  <joint name="base_link-wbase" type="fixed">
    <parent link="base_link"/>
    <child link="wbase"/>
    <origin xyz="0 0 0.245" rpy="0 0 0"/>
  </joint>

</robot>
