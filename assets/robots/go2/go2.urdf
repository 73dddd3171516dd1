<?xml version="1.0" encoding="utf-8"?>
<!--
  Go2-class quadruped (second test robot for the URDF loader).

  Authored for this project from the public numbers of Unitree's go2_description URDF
  (unitreerobotics/unitree_ros, robots/go2_description/urdf/go2_description.urdf, version with rotor links
  read at commit a3b70cae6fd4; BSD-3-Clause, (c) Unitree Robotics). Masses, inertias, joint frames, limits
  and collision primitives follow that file; visuals and materials are omitted; no upstream file was copied.

  Differences from the ALMA file, on purpose, to exercise the loader:
    - the root link "base" carries its own inertial;
    - joint frames are axis-aligned with rpy 0 and per-joint axes (0 1 0)/(1 0 0);
    - massive fixed children: the 12 *_rotor links (0.089 kg each) and the head links;
    - collision-only fixed links without an inertial (*_calflower, *_calflower1) and sensor frames without an
      inertial (imu, radar (pitched), front_camera);
    - exactly ONE mesh collision (base, trunk.dae): a primitive-only loader should skip it with a warning
      and keep the primitive base box.

  Total mass: 6.921 (base) + 0.002 (head) + 4 x (0.678 + 1.152 + 0.154 + 0.04 + 3 x 0.089) = 16.087 kg.
  Calf joints: effort 45.43 N m, velocity 15.70 rad/s (same motor as hip/thigh, 23.7 N m / 30.1 rad/s,
  behind an extra ~1.92:1 reduction).
-->
<robot name="go2">

  <!-- ============================== trunk ============================== -->
  <link name="base">
    <inertial>
      <origin xyz="0.021112 0 -0.005366" rpy="0 0 0"/>
      <mass value="6.921"/>
      <inertia ixx="0.02448" ixy="0.00012166" ixz="0.0014849" iyy="0.098077" iyz="-3.12e-5" izz="0.107"/>
    </inertial>
    <collision name="base_box">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><box size="0.3762 0.0935 0.114"/></geometry>
    </collision>
    <!-- Deliberate mesh collider: the loader supports primitives only and must skip this one with a
         warning (the base box above is the trunk collider). Keep exactly one mesh in this file. -->
    <collision name="base_mesh">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><mesh filename="package://go2_description/meshes/trunk.dae"/></geometry>
    </collision>
  </link>

  <link name="Head_upper">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.001"/>
      <inertia ixx="9.6e-6" ixy="0" ixz="0" iyy="9.6e-6" iyz="0" izz="9.6e-6"/>
    </inertial>
    <collision name="head_upper">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.05" length="0.09"/></geometry>
    </collision>
  </link>
  <joint name="Head_upper_joint" type="fixed">
    <origin xyz="0.285 0 0.01" rpy="0 0 0"/>
    <parent link="base"/>
    <child link="Head_upper"/>
  </joint>
  <link name="Head_lower">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.001"/>
      <inertia ixx="9.6e-6" ixy="0" ixz="0" iyy="9.6e-6" iyz="0" izz="9.6e-6"/>
    </inertial>
    <collision name="head_lower">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.047"/></geometry>
    </collision>
  </link>
  <joint name="Head_lower_joint" type="fixed">
    <origin xyz="0.008 0 -0.07" rpy="0 0 0"/>
    <parent link="Head_upper"/>
    <child link="Head_lower"/>
  </joint>

  <link name="imu">
    <!-- sensor frame, no inertial -->
  </link>
  <joint name="imu_joint" type="fixed">
    <origin xyz="-0.02557 0 0.04232" rpy="0 0 0"/>
    <parent link="base"/>
    <child link="imu"/>
  </joint>
  <link name="radar">
    <!-- sensor frame, no inertial; pitched frame -->
  </link>
  <joint name="radar_joint" type="fixed">
    <origin xyz="0.28945 0 -0.046825" rpy="0 2.8782000000000001 0"/>
    <parent link="base"/>
    <child link="radar"/>
  </joint>
  <link name="front_camera">
    <!-- sensor frame, no inertial -->
  </link>
  <joint name="front_camera_joint" type="fixed">
    <origin xyz="0.32715 -3e-5 0.04297" rpy="0 0 0"/>
    <parent link="base"/>
    <child link="front_camera"/>
  </joint>

  <!-- ============================== leg FL ============================== -->
  <link name="FL_hip">
    <inertial>
      <origin xyz="-0.0054 0.00194 -0.000105" rpy="0 0 0"/>
      <mass value="0.678"/>
      <inertia ixx="0.00048" ixy="-3.01e-6" ixz="1.11e-6" iyy="0.000884" iyz="-1.42e-6" izz="0.000596"/>
    </inertial>
    <collision name="FL_hip">
      <origin xyz="0 0.08 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.046" length="0.04"/></geometry>
    </collision>
  </link>
  <joint name="FL_hip_joint" type="revolute">
    <origin xyz="0.1934 0.0465 0" rpy="0 0 0"/>
    <parent link="base"/>
    <child link="FL_hip"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1.0472" upper="1.0472" effort="23.7" velocity="30.1"/>
  </joint>
  <link name="FL_hip_rotor">
    <!-- hip motor rotor, fixed to the trunk -->
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.089"/>
      <inertia ixx="0.000111842" ixy="0" ixz="0" iyy="5.9647e-5" iyz="0" izz="5.9647e-5"/>
    </inertial>
  </link>
  <joint name="FL_hip_rotor_joint" type="fixed">
    <origin xyz="0.11215 0.04675 0" rpy="0 0 0"/>
    <parent link="base"/>
    <child link="FL_hip_rotor"/>
  </joint>
  <link name="FL_thigh">
    <inertial>
      <origin xyz="-0.00374 -0.0223 -0.0327" rpy="0 0 0"/>
      <mass value="1.152"/>
      <inertia ixx="0.00584" ixy="8.72e-5" ixz="-0.000289" iyy="0.0058" iyz="0.000808" izz="0.00103"/>
    </inertial>
    <collision name="FL_thigh">
      <origin xyz="0 0 -0.1065" rpy="0 1.5707963267948966 0"/>
      <geometry><box size="0.213 0.0245 0.034"/></geometry>
    </collision>
  </link>
  <joint name="FL_thigh_joint" type="revolute">
    <origin xyz="0 0.0955 0" rpy="0 0 0"/>
    <parent link="FL_hip"/>
    <child link="FL_thigh"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.5708" upper="3.4907" effort="23.7" velocity="30.1"/>
  </joint>
  <link name="FL_thigh_rotor">
    <!-- thigh motor rotor, fixed to the hip -->
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.089"/>
      <inertia ixx="5.9647e-5" ixy="0" ixz="0" iyy="0.000111842" iyz="0" izz="5.9647e-5"/>
    </inertial>
  </link>
  <joint name="FL_thigh_rotor_joint" type="fixed">
    <origin xyz="0 -0.00015 0" rpy="0 0 0"/>
    <parent link="FL_hip"/>
    <child link="FL_thigh_rotor"/>
  </joint>
  <link name="FL_calf">
    <!-- upper-calf collider starts at the knee (knee contact) -->
    <inertial>
      <origin xyz="0.00548 -0.000975 -0.115" rpy="0 0 0"/>
      <mass value="0.154"/>
      <inertia ixx="0.00108" ixy="3.4e-7" ixz="1.72e-5" iyy="0.0011" iyz="8.28e-6" izz="3.29e-5"/>
    </inertial>
    <collision name="FL_calf_upper">
      <origin xyz="0.008 0 -0.06" rpy="0 -0.20999999999999999 0"/>
      <geometry><cylinder radius="0.012" length="0.12"/></geometry>
    </collision>
  </link>
  <joint name="FL_calf_joint" type="revolute">
    <origin xyz="0 0 -0.213" rpy="0 0 0"/>
    <parent link="FL_thigh"/>
    <child link="FL_calf"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.7227" upper="-0.83776" effort="45.43" velocity="15.7"/>
  </joint>
  <link name="FL_calf_rotor">
    <!-- calf motor rotor, fixed to the thigh -->
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.089"/>
      <inertia ixx="5.9647e-5" ixy="0" ixz="0" iyy="0.000111842" iyz="0" izz="5.9647e-5"/>
    </inertial>
  </link>
  <joint name="FL_calf_rotor_joint" type="fixed">
    <origin xyz="0 -0.03235 0" rpy="0 0 0"/>
    <parent link="FL_thigh"/>
    <child link="FL_calf_rotor"/>
  </joint>
  <link name="FL_calflower">
    <!-- collision only -->
    <collision name="FL_calflower">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.011" length="0.065"/></geometry>
    </collision>
  </link>
  <joint name="FL_calflower_joint" type="fixed">
    <origin xyz="0.02 0 -0.148" rpy="0 0.050000000000000003 0"/>
    <parent link="FL_calf"/>
    <child link="FL_calflower"/>
  </joint>
  <link name="FL_calflower1">
    <!-- collision only -->
    <collision name="FL_calflower1">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.0155" length="0.03"/></geometry>
    </collision>
  </link>
  <joint name="FL_calflower1_joint" type="fixed">
    <origin xyz="-0.01 0 -0.04" rpy="0 0.47999999999999998 0"/>
    <parent link="FL_calflower"/>
    <child link="FL_calflower1"/>
  </joint>
  <link name="FL_foot">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.04"/>
      <inertia ixx="9.6e-6" ixy="0" ixz="0" iyy="9.6e-6" iyz="0" izz="9.6e-6"/>
    </inertial>
    <collision name="FL_foot">
      <origin xyz="-0.002 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.022"/></geometry>
    </collision>
  </link>
  <joint name="FL_foot_joint" type="fixed">
    <origin xyz="0 0 -0.213" rpy="0 0 0"/>
    <parent link="FL_calf"/>
    <child link="FL_foot"/>
  </joint>

  <!-- ============================== leg FR ============================== -->
  <link name="FR_hip">
    <inertial>
      <origin xyz="-0.0054 -0.00194 -0.000105" rpy="0 0 0"/>
      <mass value="0.678"/>
      <inertia ixx="0.00048" ixy="3.01e-6" ixz="1.11e-6" iyy="0.000884" iyz="1.42e-6" izz="0.000596"/>
    </inertial>
    <collision name="FR_hip">
      <origin xyz="0 -0.08 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.046" length="0.04"/></geometry>
    </collision>
  </link>
  <joint name="FR_hip_joint" type="revolute">
    <origin xyz="0.1934 -0.0465 0" rpy="0 0 0"/>
    <parent link="base"/>
    <child link="FR_hip"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1.0472" upper="1.0472" effort="23.7" velocity="30.1"/>
  </joint>
  <link name="FR_hip_rotor">
    <!-- hip motor rotor, fixed to the trunk -->
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.089"/>
      <inertia ixx="0.000111842" ixy="0" ixz="0" iyy="5.9647e-5" iyz="0" izz="5.9647e-5"/>
    </inertial>
  </link>
  <joint name="FR_hip_rotor_joint" type="fixed">
    <origin xyz="0.11215 -0.04675 0" rpy="0 0 0"/>
    <parent link="base"/>
    <child link="FR_hip_rotor"/>
  </joint>
  <link name="FR_thigh">
    <inertial>
      <origin xyz="-0.00374 0.0223 -0.0327" rpy="0 0 0"/>
      <mass value="1.152"/>
      <inertia ixx="0.00584" ixy="-8.72e-5" ixz="-0.000289" iyy="0.0058" iyz="-0.000808" izz="0.00103"/>
    </inertial>
    <collision name="FR_thigh">
      <origin xyz="0 0 -0.1065" rpy="0 1.5707963267948966 0"/>
      <geometry><box size="0.213 0.0245 0.034"/></geometry>
    </collision>
  </link>
  <joint name="FR_thigh_joint" type="revolute">
    <origin xyz="0 -0.0955 0" rpy="0 0 0"/>
    <parent link="FR_hip"/>
    <child link="FR_thigh"/>
    <axis xyz="0 1 0"/>
    <limit lower="-1.5708" upper="3.4907" effort="23.7" velocity="30.1"/>
  </joint>
  <link name="FR_thigh_rotor">
    <!-- thigh motor rotor, fixed to the hip -->
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.089"/>
      <inertia ixx="5.9647e-5" ixy="0" ixz="0" iyy="0.000111842" iyz="0" izz="5.9647e-5"/>
    </inertial>
  </link>
  <joint name="FR_thigh_rotor_joint" type="fixed">
    <origin xyz="0 0.00015 0" rpy="0 0 0"/>
    <parent link="FR_hip"/>
    <child link="FR_thigh_rotor"/>
  </joint>
  <link name="FR_calf">
    <!-- upper-calf collider starts at the knee (knee contact) -->
    <inertial>
      <origin xyz="0.00548 0.000975 -0.115" rpy="0 0 0"/>
      <mass value="0.154"/>
      <inertia ixx="0.00108" ixy="-3.4e-7" ixz="1.72e-5" iyy="0.0011" iyz="-8.28e-6" izz="3.29e-5"/>
    </inertial>
    <collision name="FR_calf_upper">
      <origin xyz="0.01 0 -0.06" rpy="0 -0.20000000000000001 0"/>
      <geometry><cylinder radius="0.013" length="0.12"/></geometry>
    </collision>
  </link>
  <joint name="FR_calf_joint" type="revolute">
    <origin xyz="0 0 -0.213" rpy="0 0 0"/>
    <parent link="FR_thigh"/>
    <child link="FR_calf"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.7227" upper="-0.83776" effort="45.43" velocity="15.7"/>
  </joint>
  <link name="FR_calf_rotor">
    <!-- calf motor rotor, fixed to the thigh -->
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.089"/>
      <inertia ixx="5.9647e-5" ixy="0" ixz="0" iyy="0.000111842" iyz="0" izz="5.9647e-5"/>
    </inertial>
  </link>
  <joint name="FR_calf_rotor_joint" type="fixed">
    <origin xyz="0 0.03235 0" rpy="0 0 0"/>
    <parent link="FR_thigh"/>
    <child link="FR_calf_rotor"/>
  </joint>
  <link name="FR_calflower">
    <!-- collision only -->
    <collision name="FR_calflower">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.011" length="0.065"/></geometry>
    </collision>
  </link>
  <joint name="FR_calflower_joint" type="fixed">
    <origin xyz="0.02 0 -0.148" rpy="0 0.050000000000000003 0"/>
    <parent link="FR_calf"/>
    <child link="FR_calflower"/>
  </joint>
  <link name="FR_calflower1">
    <!-- collision only -->
    <collision name="FR_calflower1">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.0155" length="0.03"/></geometry>
    </collision>
  </link>
  <joint name="FR_calflower1_joint" type="fixed">
    <origin xyz="-0.01 0 -0.04" rpy="0 0.47999999999999998 0"/>
    <parent link="FR_calflower"/>
    <child link="FR_calflower1"/>
  </joint>
  <link name="FR_foot">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.04"/>
      <inertia ixx="9.6e-6" ixy="0" ixz="0" iyy="9.6e-6" iyz="0" izz="9.6e-6"/>
    </inertial>
    <collision name="FR_foot">
      <origin xyz="-0.002 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.022"/></geometry>
    </collision>
  </link>
  <joint name="FR_foot_joint" type="fixed">
    <origin xyz="0 0 -0.213" rpy="0 0 0"/>
    <parent link="FR_calf"/>
    <child link="FR_foot"/>
  </joint>

  <!-- ============================== leg RL ============================== -->
  <link name="RL_hip">
    <inertial>
      <origin xyz="0.0054 0.00194 -0.000105" rpy="0 0 0"/>
      <mass value="0.678"/>
      <inertia ixx="0.00048" ixy="3.01e-6" ixz="-1.11e-6" iyy="0.000884" iyz="-1.42e-6" izz="0.000596"/>
    </inertial>
    <collision name="RL_hip">
      <origin xyz="0 0.08 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.046" length="0.04"/></geometry>
    </collision>
  </link>
  <joint name="RL_hip_joint" type="revolute">
    <origin xyz="-0.1934 0.0465 0" rpy="0 0 0"/>
    <parent link="base"/>
    <child link="RL_hip"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1.0472" upper="1.0472" effort="23.7" velocity="30.1"/>
  </joint>
  <link name="RL_hip_rotor">
    <!-- hip motor rotor, fixed to the trunk -->
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.089"/>
      <inertia ixx="0.000111842" ixy="0" ixz="0" iyy="5.9647e-5" iyz="0" izz="5.9647e-5"/>
    </inertial>
  </link>
  <joint name="RL_hip_rotor_joint" type="fixed">
    <origin xyz="-0.11215 0.04675 0" rpy="0 0 0"/>
    <parent link="base"/>
    <child link="RL_hip_rotor"/>
  </joint>
  <link name="RL_thigh">
    <inertial>
      <origin xyz="-0.00374 -0.0223 -0.0327" rpy="0 0 0"/>
      <mass value="1.152"/>
      <inertia ixx="0.00584" ixy="8.72e-5" ixz="-0.000289" iyy="0.0058" iyz="0.000808" izz="0.00103"/>
    </inertial>
    <collision name="RL_thigh">
      <origin xyz="0 0 -0.1065" rpy="0 1.5707963267948966 0"/>
      <geometry><box size="0.213 0.0245 0.034"/></geometry>
    </collision>
  </link>
  <joint name="RL_thigh_joint" type="revolute">
    <origin xyz="0 0.0955 0" rpy="0 0 0"/>
    <parent link="RL_hip"/>
    <child link="RL_thigh"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.5236" upper="4.5379" effort="23.7" velocity="30.1"/>
  </joint>
  <link name="RL_thigh_rotor">
    <!-- thigh motor rotor, fixed to the hip -->
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.089"/>
      <inertia ixx="5.9647e-5" ixy="0" ixz="0" iyy="0.000111842" iyz="0" izz="5.9647e-5"/>
    </inertial>
  </link>
  <joint name="RL_thigh_rotor_joint" type="fixed">
    <origin xyz="0 -0.00015 0" rpy="0 0 0"/>
    <parent link="RL_hip"/>
    <child link="RL_thigh_rotor"/>
  </joint>
  <link name="RL_calf">
    <!-- upper-calf collider starts at the knee (knee contact) -->
    <inertial>
      <origin xyz="0.00548 -0.000975 -0.115" rpy="0 0 0"/>
      <mass value="0.154"/>
      <inertia ixx="0.00108" ixy="3.4e-7" ixz="1.72e-5" iyy="0.0011" iyz="8.28e-6" izz="3.29e-5"/>
    </inertial>
    <collision name="RL_calf_upper">
      <origin xyz="0.01 0 -0.06" rpy="0 -0.20000000000000001 0"/>
      <geometry><cylinder radius="0.013" length="0.12"/></geometry>
    </collision>
  </link>
  <joint name="RL_calf_joint" type="revolute">
    <origin xyz="0 0 -0.213" rpy="0 0 0"/>
    <parent link="RL_thigh"/>
    <child link="RL_calf"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.7227" upper="-0.83776" effort="45.43" velocity="15.7"/>
  </joint>
  <link name="RL_calf_rotor">
    <!-- calf motor rotor, fixed to the thigh -->
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.089"/>
      <inertia ixx="5.9647e-5" ixy="0" ixz="0" iyy="0.000111842" iyz="0" izz="5.9647e-5"/>
    </inertial>
  </link>
  <joint name="RL_calf_rotor_joint" type="fixed">
    <origin xyz="0 -0.03235 0" rpy="0 0 0"/>
    <parent link="RL_thigh"/>
    <child link="RL_calf_rotor"/>
  </joint>
  <link name="RL_calflower">
    <!-- collision only -->
    <collision name="RL_calflower">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.011" length="0.065"/></geometry>
    </collision>
  </link>
  <joint name="RL_calflower_joint" type="fixed">
    <origin xyz="0.02 0 -0.148" rpy="0 0.050000000000000003 0"/>
    <parent link="RL_calf"/>
    <child link="RL_calflower"/>
  </joint>
  <link name="RL_calflower1">
    <!-- collision only -->
    <collision name="RL_calflower1">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.0155" length="0.03"/></geometry>
    </collision>
  </link>
  <joint name="RL_calflower1_joint" type="fixed">
    <origin xyz="-0.01 0 -0.04" rpy="0 0.47999999999999998 0"/>
    <parent link="RL_calflower"/>
    <child link="RL_calflower1"/>
  </joint>
  <link name="RL_foot">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.04"/>
      <inertia ixx="9.6e-6" ixy="0" ixz="0" iyy="9.6e-6" iyz="0" izz="9.6e-6"/>
    </inertial>
    <collision name="RL_foot">
      <origin xyz="-0.002 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.022"/></geometry>
    </collision>
  </link>
  <joint name="RL_foot_joint" type="fixed">
    <origin xyz="0 0 -0.213" rpy="0 0 0"/>
    <parent link="RL_calf"/>
    <child link="RL_foot"/>
  </joint>

  <!-- ============================== leg RR ============================== -->
  <link name="RR_hip">
    <inertial>
      <origin xyz="0.0054 -0.00194 -0.000105" rpy="0 0 0"/>
      <mass value="0.678"/>
      <inertia ixx="0.00048" ixy="-3.01e-6" ixz="-1.11e-6" iyy="0.000884" iyz="1.42e-6" izz="0.000596"/>
    </inertial>
    <collision name="RR_hip">
      <origin xyz="0 -0.08 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.046" length="0.04"/></geometry>
    </collision>
  </link>
  <joint name="RR_hip_joint" type="revolute">
    <origin xyz="-0.1934 -0.0465 0" rpy="0 0 0"/>
    <parent link="base"/>
    <child link="RR_hip"/>
    <axis xyz="1 0 0"/>
    <limit lower="-1.0472" upper="1.0472" effort="23.7" velocity="30.1"/>
  </joint>
  <link name="RR_hip_rotor">
    <!-- hip motor rotor, fixed to the trunk -->
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.089"/>
      <inertia ixx="0.000111842" ixy="0" ixz="0" iyy="5.9647e-5" iyz="0" izz="5.9647e-5"/>
    </inertial>
  </link>
  <joint name="RR_hip_rotor_joint" type="fixed">
    <origin xyz="-0.11215 -0.04675 0" rpy="0 0 0"/>
    <parent link="base"/>
    <child link="RR_hip_rotor"/>
  </joint>
  <link name="RR_thigh">
    <inertial>
      <origin xyz="-0.00374 0.0223 -0.0327" rpy="0 0 0"/>
      <mass value="1.152"/>
      <inertia ixx="0.00584" ixy="-8.72e-5" ixz="-0.000289" iyy="0.0058" iyz="-0.000808" izz="0.00103"/>
    </inertial>
    <collision name="RR_thigh">
      <origin xyz="0 0 -0.1065" rpy="0 1.5707963267948966 0"/>
      <geometry><box size="0.213 0.0245 0.034"/></geometry>
    </collision>
  </link>
  <joint name="RR_thigh_joint" type="revolute">
    <origin xyz="0 -0.0955 0" rpy="0 0 0"/>
    <parent link="RR_hip"/>
    <child link="RR_thigh"/>
    <axis xyz="0 1 0"/>
    <limit lower="-0.5236" upper="4.5379" effort="23.7" velocity="30.1"/>
  </joint>
  <link name="RR_thigh_rotor">
    <!-- thigh motor rotor, fixed to the hip -->
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.089"/>
      <inertia ixx="5.9647e-5" ixy="0" ixz="0" iyy="0.000111842" iyz="0" izz="5.9647e-5"/>
    </inertial>
  </link>
  <joint name="RR_thigh_rotor_joint" type="fixed">
    <origin xyz="0 0.00015 0" rpy="0 0 0"/>
    <parent link="RR_hip"/>
    <child link="RR_thigh_rotor"/>
  </joint>
  <link name="RR_calf">
    <!-- upper-calf collider starts at the knee (knee contact) -->
    <inertial>
      <origin xyz="0.00548 0.000975 -0.115" rpy="0 0 0"/>
      <mass value="0.154"/>
      <inertia ixx="0.00108" ixy="-3.4e-7" ixz="1.72e-5" iyy="0.0011" iyz="-8.28e-6" izz="3.29e-5"/>
    </inertial>
    <collision name="RR_calf_upper">
      <origin xyz="0.01 0 -0.06" rpy="0 -0.20000000000000001 0"/>
      <geometry><cylinder radius="0.013" length="0.12"/></geometry>
    </collision>
  </link>
  <joint name="RR_calf_joint" type="revolute">
    <origin xyz="0 0 -0.213" rpy="0 0 0"/>
    <parent link="RR_thigh"/>
    <child link="RR_calf"/>
    <axis xyz="0 1 0"/>
    <limit lower="-2.7227" upper="-0.83776" effort="45.43" velocity="15.7"/>
  </joint>
  <link name="RR_calf_rotor">
    <!-- calf motor rotor, fixed to the thigh -->
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.089"/>
      <inertia ixx="5.9647e-5" ixy="0" ixz="0" iyy="0.000111842" iyz="0" izz="5.9647e-5"/>
    </inertial>
  </link>
  <joint name="RR_calf_rotor_joint" type="fixed">
    <origin xyz="0 0.03235 0" rpy="0 0 0"/>
    <parent link="RR_thigh"/>
    <child link="RR_calf_rotor"/>
  </joint>
  <link name="RR_calflower">
    <!-- collision only -->
    <collision name="RR_calflower">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.011" length="0.065"/></geometry>
    </collision>
  </link>
  <joint name="RR_calflower_joint" type="fixed">
    <origin xyz="0.02 0 -0.148" rpy="0 0.050000000000000003 0"/>
    <parent link="RR_calf"/>
    <child link="RR_calflower"/>
  </joint>
  <link name="RR_calflower1">
    <!-- collision only -->
    <collision name="RR_calflower1">
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.0155" length="0.03"/></geometry>
    </collision>
  </link>
  <joint name="RR_calflower1_joint" type="fixed">
    <origin xyz="-0.01 0 -0.04" rpy="0 0.47999999999999998 0"/>
    <parent link="RR_calflower"/>
    <child link="RR_calflower1"/>
  </joint>
  <link name="RR_foot">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.04"/>
      <inertia ixx="9.6e-6" ixy="0" ixz="0" iyy="9.6e-6" iyz="0" izz="9.6e-6"/>
    </inertial>
    <collision name="RR_foot">
      <origin xyz="-0.002 0 0" rpy="0 0 0"/>
      <geometry><sphere radius="0.022"/></geometry>
    </collision>
  </link>
  <joint name="RR_foot_joint" type="fixed">
    <origin xyz="0 0 -0.213" rpy="0 0 0"/>
    <parent link="RR_calf"/>
    <child link="RR_foot"/>
  </joint>

</robot>
