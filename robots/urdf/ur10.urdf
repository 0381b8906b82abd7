<?xml version="1.0"?>
<!--
  ur10: Universal Robots UR10 (CB3).
  Written for palletwin from published kinematic facts (see shared robots/kinematics.md §1); SI units, radians.
  Joint origins = UR's nominal DH (default_kinematics.yaml) without the ~1e-11 m calibration residues,
  pi/2 and pi in full double precision. base_link = mounting face (z up); tool0 = flange face centre,
  z out of the flange (= DH frame 6 = wrist_3_link); base_link to tool0 = Rz(pi) * standard-DH T06.
  Limits: joint_limits.yaml (elbow limited to +-pi on purpose, as UR/ROS-I do).
  Inertials: UR physical_parameters.yaml (base = 4 kg solid cylinder r 0.075 m, h 0.038 m, as UR's macro).
  Collision capsules: ESTIMATED bounding capsules of the vendor collision meshes (kinematics.md §7), conservative.
  UR's base capsule is given in base_link_inertia (= base_link rotated pi about z), so that link is kept.
-->
<robot name="ur10">

  <link name="base_link"/>

  <link name="base_link_inertia">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="4.0"/>
      <inertia ixx="0.0061063308908" ixy="0" ixz="0" iyy="0.0061063308908" iyz="0" izz="0.01125"/>
    </inertial>
    <collision>
      <origin xyz="0 0.0005 0.019" rpy="0 1.5708 1.5708"/>
      <geometry>
        <capsule radius="0.077" length="0.075"/>
      </geometry>
    </collision>
  </link>

  <link name="shoulder_link">
    <inertial>
      <origin xyz="0.021 -0.027 0" rpy="1.5707963267948966 0 0"/>
      <mass value="7.1"/>
      <inertia ixx="0.03408" ixy="2e-05" ixz="-0.00425" iyy="0.03529" iyz="8e-05" izz="0.02156"/>
    </inertial>
    <collision>
      <origin xyz="0 -0.0065 -0.007" rpy="0 1.5708 1.5708"/>
      <geometry>
        <capsule radius="0.111" length="0.017"/>
      </geometry>
    </collision>
  </link>

  <link name="upper_arm_link">
    <inertial>
      <origin xyz="-0.232 0 0.158" rpy="0 0 0"/>
      <mass value="12.7"/>
      <inertia ixx="0.02814" ixy="5e-05" ixz="-0.01561" iyy="0.77068" iyz="2e-05" izz="0.76943"/>
    </inertial>
    <!-- Three capsules over slabs of the vendor mesh cut at x = -0.518 and -0.113 m
         (scripts/fit_capsules.py, 3 pieces, mesh placed by the vendor origin; 14.3 L): the shoulder housing, the tube
         (r 0.055 m) and the elbow housing. The one bounding capsule (r 0.111 m over the whole
         length, 28.4 L) was twice the tube's width. -->
    <collision>
      <origin xyz="-0.5983 -0.0007 0.1741" rpy="0 1.5708 0"/>
      <geometry>
        <capsule radius="0.082" length="0.0403"/>
      </geometry>
    </collision>
    <collision>
      <origin xyz="-0.3156 0 0.1759" rpy="0 1.5708 0"/>
      <geometry>
        <capsule radius="0.055" length="0.4057"/>
      </geometry>
    </collision>
    <collision>
      <origin xyz="-0.0084 -0.0003 0.1685" rpy="0 1.4424 0.0191"/>
      <geometry>
        <capsule radius="0.112" length="0.0238"/>
      </geometry>
    </collision>
  </link>

  <link name="forearm_link">
    <inertial>
      <origin xyz="-0.3323 0 0.068" rpy="0 0 0"/>
      <mass value="4.27"/>
      <inertia ixx="0.01014" ixy="8e-05" ixz="0.00916" iyy="0.30928" iyz="0" izz="0.30646"/>
    </inertial>
    <!-- Three capsules over slabs of the vendor mesh cut at x = -0.506 and -0.083 m
         (scripts/fit_capsules.py, 3 pieces, mesh placed by the vendor origin; 7.6 L): the elbow housing, the tube
         (r 0.044 m) and the wrist-1 end. The earlier hand-made pair (elbow r 0.085, tube r 0.062)
         left the wrist end of the mesh 22 mm outside (scripts/check_capsules.py). -->
    <collision>
      <origin xyz="-0.5685 -0.0002 0.0541" rpy="0 1.5708 0"/>
      <geometry>
        <capsule radius="0.072" length="0.0210"/>
      </geometry>
    </collision>
    <collision>
      <origin xyz="-0.2980 0 0.0482" rpy="0 1.5708 0"/>
      <geometry>
        <capsule radius="0.044" length="0.4169"/>
      </geometry>
    </collision>
    <collision>
      <origin xyz="-0.0088 -0.0004 0.0544" rpy="0 1.3826 -0.0163"/>
      <geometry>
        <capsule radius="0.084" length="0.0195"/>
      </geometry>
    </collision>
  </link>

  <link name="wrist_1_link">
    <inertial>
      <origin xyz="0 -0.018 0.007" rpy="1.5707963267948966 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.00296" ixy="-1e-05" ixz="0" iyy="0.00222" iyz="-0.00024" izz="0.00258"/>
    </inertial>
    <collision>
      <origin xyz="0 -0.006 -0.0055" rpy="0 0 0"/>
      <geometry>
        <capsule radius="0.071" length="0.013"/>
      </geometry>
    </collision>
  </link>

  <link name="wrist_2_link">
    <inertial>
      <origin xyz="0 0.018 -0.007" rpy="-1.5707963267948966 0 0"/>
      <mass value="2.0"/>
      <inertia ixx="0.00296" ixy="-1e-05" ixz="0" iyy="0.00222" iyz="-0.00024" izz="0.00258"/>
    </inertial>
    <collision>
      <origin xyz="0 0.006 -0.002" rpy="0 0 0"/>
      <geometry>
        <capsule radius="0.071" length="0.012"/>
      </geometry>
    </collision>
  </link>

  <link name="wrist_3_link">
    <inertial>
      <origin xyz="0 0 -0.026" rpy="0 0 0"/>
      <mass value="0.365"/>
      <inertia ixx="0.0004" ixy="0" ixz="0" iyy="0.00041" iyz="0" izz="0.00034"/>
    </inertial>
    <collision>
      <origin xyz="-0.0005 -0.001 -0.022" rpy="0 1.5708 0"/>
      <geometry>
        <capsule radius="0.046" length="0.001"/>
      </geometry>
    </collision>
  </link>

  <link name="tool0"/>

  <link name="flange"/>

  <link name="base"/>

  <link name="ft_frame"/>

  <joint name="base_link-base_link_inertia" type="fixed">
    <parent link="base_link"/>
    <child link="base_link_inertia"/>
    <origin xyz="0 0 0" rpy="0 0 3.141592653589793"/>
  </joint>

  <joint name="shoulder_pan_joint" type="revolute">
    <parent link="base_link_inertia"/>
    <child link="shoulder_link"/>
    <origin xyz="0 0 0.1273" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" velocity="2.0943951023931953" effort="330"/>
  </joint>

  <joint name="shoulder_lift_joint" type="revolute">
    <parent link="shoulder_link"/>
    <child link="upper_arm_link"/>
    <origin xyz="0 0 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" velocity="2.0943951023931953" effort="330"/>
  </joint>

  <joint name="elbow_joint" type="revolute">
    <parent link="upper_arm_link"/>
    <child link="forearm_link"/>
    <origin xyz="-0.612 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.141592653589793" upper="3.141592653589793" velocity="3.141592653589793" effort="150"/>
  </joint>

  <joint name="wrist_1_joint" type="revolute">
    <parent link="forearm_link"/>
    <child link="wrist_1_link"/>
    <origin xyz="-0.5723 0 0.163941" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" velocity="3.141592653589793" effort="56"/>
  </joint>

  <joint name="wrist_2_joint" type="revolute">
    <parent link="wrist_1_link"/>
    <child link="wrist_2_link"/>
    <origin xyz="0 -0.1157 0" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" velocity="3.141592653589793" effort="56"/>
  </joint>

  <joint name="wrist_3_joint" type="revolute">
    <parent link="wrist_2_link"/>
    <child link="wrist_3_link"/>
    <origin xyz="0 0.0922 0" rpy="1.5707963267948966 3.141592653589793 3.141592653589793"/>
    <axis xyz="0 0 1"/>
    <limit lower="-6.283185307179586" upper="6.283185307179586" velocity="3.141592653589793" effort="56"/>
  </joint>

  <!-- tool0 = wrist_3_link (UR/ROS-I tool0 with zero TCP: z out of the flange) -->

  <joint name="wrist_3_link-tool0" type="fixed">
    <parent link="wrist_3_link"/>
    <child link="tool0"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
  </joint>

  <!-- side frames: ROS-I flange (x out of the flange), UR controller base frame, F/T sensor frame -->

  <joint name="wrist_3_link-flange" type="fixed">
    <parent link="wrist_3_link"/>
    <child link="flange"/>
    <origin xyz="0 0 0" rpy="0 -1.5707963267948966 -1.5707963267948966"/>
  </joint>

  <joint name="base_link-base_fixed_joint" type="fixed">
    <parent link="base_link"/>
    <child link="base"/>
    <origin xyz="0 0 0" rpy="0 0 3.141592653589793"/>
  </joint>

  <joint name="wrist_3_link-ft_frame" type="fixed">
    <parent link="wrist_3_link"/>
    <child link="ft_frame"/>
    <origin xyz="0 0 0" rpy="3.141592653589793 0 0"/>
  </joint>

</robot>
