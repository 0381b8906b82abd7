<?xml version="1.0"?>
<!--
  h2515: Doosan Robotics H2515.
  Written for palletwin from published kinematic facts (see shared robots/kinematics.md §3); SI units, radians.
  Joint origins as Doosan's dsr_description2 URDF but with EXACT pi/2 (we model the controller's DH kinematics);
  the published ROS file writes pi/2 as 1.571, which moves the flange by <= 0.36 mm on kinematics.md's 21 samples;
  a denser search over the full joint range here found up to 0.50 mm and 9.4e-4 rad (0.054 deg).
  base_link = mounting face (z up), J2 axis 0.3443 m above it and 0.0099 m off-centre in y.
  link_6 = Doosan flange frame (flange face centre, z out) = modified-DH T06; tool0 = link_6 (identity).
  Limits: hardware range of the controller file (MoveIt's joint_limits.yaml is tighter, a planning choice).
  Inertials: Doosan's URDF (dsr_description2).
  Collision capsules: ESTIMATED bounding capsules of the vendor collision meshes (kinematics.md §7), conservative;
  checked against the environment and the held box. link_2 and link_4 have one capsule per vendor mesh (Doosan
  splits them into housings and tubes), fitted by scripts/fit_capsules.py: the single §7 capsules (r 0.161 / 0.108 m)
  stood 3-8 cm out from the upper arm and forearm tubes, and kept the forearm off two corner boxes of the medium
  pallet (docs/results/chapter1.md). Link against link, link_2 to link_5 use Doosan's official
  controller capsules instead (DRCF BV/MF_H2515.xml, kinematics.md §7, <collision name="self_collision">): the
  controller stops the real arm on those, and the mesh-bound ones (r 0.161 / 0.108 m on link_2 / link_4) overlap
  once the elbow folds past ~135 deg, which put every ready pose near the base in self-collision.
-->
<robot name="h2515">

  <link name="base_link">
    <inertial>
      <origin xyz="-1.8e-05 -0.002377 0.095608" rpy="0 0 0"/>
      <mass value="8.537"/>
      <inertia ixx="0.078238" ixy="3.026e-05" ixz="1.7626e-05" iyy="0.077909" iyz="-0.00099645" izz="0.068138"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0.077" rpy="0 0 0"/>
      <geometry>
        <capsule radius="0.124" length="0.152"/>
      </geometry>
    </collision>
  </link>

  <link name="link_1">
    <inertial>
      <origin xyz="-5.3e-05 0.11854 -0.059979" rpy="0 0 0"/>
      <mass value="20.253"/>
      <inertia ixx="0.52872" ixy="-5.7923e-05" ixz="-7.341e-06" iyy="0.27999" iyz="-0.149" izz="0.34741"/>
    </inertial>
    <collision>
      <origin xyz="0 0.0115 -0.009" rpy="0 1.5708 1.5708"/>
      <geometry>
        <capsule radius="0.153" length="0.029"/>
      </geometry>
    </collision>
  </link>

  <link name="link_2">
    <inertial>
      <origin xyz="0.35729 -2.4e-05 0.22527" rpy="0 0 0"/>
      <mass value="28.111"/>
      <inertia ixx="0.15204" ixy="-0.00010891" ixz="0.107" iyy="2.5113" iyz="-5.2156e-05" izz="2.4697"/>
    </inertial>
    <!-- one capsule per vendor collision mesh (H2515_2_0 shoulder housing, 2_1 upper arm, 2_2 elbow
         housing; scripts/fit_capsules.py, one per file): 40 L instead of the single 75 L capsule of §7 -->
    <collision>
      <origin xyz="0.0300 0.0000 0.2226" rpy="0 0.0000 0.0000"/>
      <geometry>
        <capsule radius="0.136" length="0.1417"/>
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.3818 0.0000 0.2252" rpy="0 1.5708 0.0000"/>
      <geometry>
        <capsule radius="0.083" length="0.4866"/>
      </geometry>
    </collision>
    <collision>
      <origin xyz="0.7564 0.0000 0.2286" rpy="0 1.5708 1.5708"/>
      <geometry>
        <capsule radius="0.127" length="0.0012"/>
      </geometry>
    </collision>
    <!-- self-collision model: Doosan controller capsule(s), kinematics.md §7, in this link frame -->
    <collision name="self_collision">
      <origin xyz="0.0010 0.0000 0.1275" rpy="0 0.0000 0.0000"/>
      <geometry>
        <capsule radius="0.145" length="0.2750"/>
      </geometry>
    </collision>
    <collision name="self_collision">
      <origin xyz="0.3610 0.0000 0.2500" rpy="0 1.5708 0.0000"/>
      <geometry>
        <capsule radius="0.120" length="0.7500"/>
      </geometry>
    </collision>
  </link>

  <link name="link_3">
    <inertial>
      <origin xyz="-6.5e-05 -0.0074124 0.049527" rpy="0 0 0"/>
      <mass value="6.421"/>
      <inertia ixx="0.042338" ixy="2.9627e-05" ixz="-1.1919e-05" iyy="0.039418" iyz="-0.0029936" izz="0.028103"/>
    </inertial>
    <collision>
      <origin xyz="0 0.004 0.027" rpy="0 0 0"/>
      <geometry>
        <capsule radius="0.108" length="0.058"/>
      </geometry>
    </collision>
    <!-- self-collision model: Doosan controller capsule(s), kinematics.md §7, in this link frame -->
    <collision name="self_collision">
      <origin xyz="0.0000 -0.0510 0.0100" rpy="0 1.5708 -1.5708"/>
      <geometry>
        <capsule radius="0.090" length="0.1900"/>
      </geometry>
    </collision>
  </link>

  <link name="link_4">
    <inertial>
      <origin xyz="7.9e-05 0.13068 -0.17947" rpy="0 0 0"/>
      <mass value="7.295"/>
      <inertia ixx="0.41598" ixy="-6.9414e-05" ixz="-0.00010777" iyy="0.36426" iyz="-0.12499" izz="0.075756"/>
    </inertial>
    <!-- one capsule per vendor collision mesh (H2515_4_0 forearm, 4_1 wrist housing): 16 L instead of
         the single 25 L capsule (r 0.108) of §7 -->
    <collision>
      <origin xyz="0.0000 0.0990 -0.3115" rpy="0 0.5009 1.5710"/>
      <geometry>
        <capsule radius="0.079" length="0.4249"/>
      </geometry>
    </collision>
    <collision>
      <origin xyz="-0.0000 0.1871 -0.0228" rpy="0 1.5924 1.5676"/>
      <geometry>
        <capsule radius="0.092" length="0.0862"/>
      </geometry>
    </collision>
    <!-- self-collision model: Doosan controller capsule(s), kinematics.md §7, in this link frame -->
    <collision name="self_collision">
      <origin xyz="0.0000 0.1225 -0.2380" rpy="0 0.4465 1.5708"/>
      <geometry>
        <capsule radius="0.080" length="0.5211"/>
      </geometry>
    </collision>
  </link>

  <link name="link_5">
    <inertial>
      <origin xyz="-6.1e-05 -0.000589 0.048788" rpy="0 0 0"/>
      <mass value="4.099"/>
      <inertia ixx="0.024784" ixy="2.2652e-05" ixz="-5.8056e-06" iyy="0.024229" iyz="5.8109e-05" izz="0.012218"/>
    </inertial>
    <collision>
      <origin xyz="0 0.007 0.03" rpy="0 2.3086 1.5708"/>
      <geometry>
        <capsule radius="0.101" length="0.0297"/>
      </geometry>
    </collision>
    <!-- self-collision model: Doosan controller capsule(s), kinematics.md §7, in this link frame -->
    <collision name="self_collision">
      <origin xyz="0.0000 -0.0020 0.0000" rpy="0 1.5708 -1.5708"/>
      <geometry>
        <capsule radius="0.055" length="0.1500"/>
      </geometry>
    </collision>
  </link>

  <link name="link_6">
    <inertial>
      <origin xyz="-3.3e-05 1.2e-05 -0.049444" rpy="0 0 0"/>
      <mass value="0.897"/>
      <inertia ixx="0.0081209" ixy="7.9444e-06" ixz="7.3951e-06" iyy="0.0071981" iyz="4.2669e-06" izz="0.0079983"/>
    </inertial>
    <collision>
      <origin xyz="0.001 0.0005 -0.035" rpy="0 1.5708 0.4636"/>
      <geometry>
        <capsule radius="0.051" length="0.0022"/>
      </geometry>
    </collision>
  </link>

  <link name="tool0"/>

  <!-- EXACT pi/2 below (controller DH kinematics); the published ROS file uses 1.571, moving the flange by <= 0.36 mm (kinematics.md; up to 0.50 mm over the full joint range) -->

  <joint name="joint_1" type="revolute">
    <parent link="base_link"/>
    <child link="link_1"/>
    <origin xyz="0 0 0.3443" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" velocity="1.7453292519943295" effort="372"/>
  </joint>

  <joint name="joint_2" type="revolute">
    <parent link="link_1"/>
    <child link="link_2"/>
    <origin xyz="0 0.0099 0" rpy="0 -1.5707963267948966 -1.5707963267948966"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.181661564992912" upper="2.181661564992912" velocity="1.3962634015954636" effort="372"/>
  </joint>

  <joint name="joint_3" type="revolute">
    <parent link="link_2"/>
    <child link="link_3"/>
    <origin xyz="0.7595 0 0" rpy="0 0 1.5707963267948966"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.792526803190927" upper="2.792526803190927" velocity="1.7453292519943295" effort="372"/>
  </joint>

  <joint name="joint_4" type="revolute">
    <parent link="link_3"/>
    <child link="link_4"/>
    <origin xyz="0 -0.6195 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" velocity="3.141592653589793" effort="163"/>
  </joint>

  <joint name="joint_5" type="revolute">
    <parent link="link_4"/>
    <child link="link_5"/>
    <origin xyz="0 0 0" rpy="-1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" velocity="3.141592653589793" effort="96"/>
  </joint>

  <joint name="joint_6" type="revolute">
    <parent link="link_5"/>
    <child link="link_6"/>
    <origin xyz="0 -0.121 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" velocity="3.9269908169872414" effort="50"/>
  </joint>

  <!-- tool0 = link_6 (Doosan's flange frame, z out of the flange) -->

  <joint name="link_6-tool0" type="fixed">
    <parent link="link_6"/>
    <child link="tool0"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>

</robot>
