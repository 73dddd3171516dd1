<?xml version="1.0" encoding="utf-8"?>
<!--
  ALMA-like legged manipulator: an ANYmal-D-like quadruped with a 6-DoF DynaArm (arowana4 geometry).

  Authored for this project from published numbers (no upstream file was copied).
  All geometry, limits and inertials come from the project reference notes
  /work/shared/reference/robot-and-training-facts.md:
    - legs and trunk ... section 1.2 (joints, axes, limits), 1.3 (fixed-joint chain), 1.4 (inertials),
                         1.5 (collision primitives); numbers originate from ANYbotics' anymal_d_simple_description
                         (BSD-3-Clause, (c) ANYbotics AG 2023).
    - arm .............. section 2.2 (arowana4 chain, inertials, collision cylinders); numbers originate from
                         Duatic's dynaarm_description (BSD-3-Clause, (c) Duatic AG 2024).
    - arm mount ........ NOT public (section 2.6); chosen here, see the comment at joint "arm_mount".

  Conventions: SI units. Frames follow the ANYmal base frame (x forward, y left, z up).
  Only primitive collision shapes are used (box, cylinder, sphere); there are no visuals.
  Fixed joints are kept on purpose (trunk parts, drive housings, foot frames, arm base, ee frame), so a
  loader that merges fixed links into their moving parent is exercised.

  Masses: legs + trunk 51.53926 kg (section 1.1 gives 51.539 kg), arm 9.165 kg, total 60.70426 kg.

  Collision layout (matters for contact classification):
    base           : trunk box 0.894 x 0.1615 x 0.256, lidar cylinder
    *_HAA_drive    : HAA drive-housing cylinder (rigidly on the trunk)
    *_HFE_drive, *_thigh_fixed, *_KFE_drive : thigh primitives (the KFE drive cylinder sits at the knee)
    *_SHANK        : knee cylinder r 0.071 + shank box  (knee contact)
    *_shank_fixed  : shin cylinder
    *_FOOT         : foot sphere r 0.031455 only        (foot contact)
  Note: *_SHANK, *_shank_fixed and *_FOOT are one rigid body after fixed-joint merging; a loader must keep
  track of which link a collider came from to tell a foot contact from a knee contact.
-->
<robot name="alma">

  <!-- ============================== trunk ============================== -->
  <!-- Root link: no inertial on purpose (as in the ANYmal D description); the trunk mass sits on the fixed
       children base_inertia, battery, trunk_extras and the four *_HAA_drive housings. -->
  <link name="base">
    <collision name="base_box">
      <origin xyz="0 0 0.016" rpy="0 0 0"/>
      <geometry><box size="0.894 0.1615 0.256"/></geometry>
    </collision>
    <collision name="base_lidar">
      <origin xyz="-0.31 0 0.1585" rpy="0 0 0"/>
      <geometry><cylinder radius="0.07" length="0.1355"/></geometry>
    </collision>
  </link>

  <link name="base_inertia">
    <!-- trunk structure (section 1.4 base_inertia) -->
    <inertial>
      <origin xyz="-0.02148 0.00173 -0.04417" rpy="0 0 0"/>
      <mass value="8.27629"/>
      <inertia ixx="0.06185585085" ixy="0.00052357046" ixz="-0.02204886469" iyy="0.4646785341" iyz="0.00058724812" izz="0.4716211924"/>
    </inertial>
  </link>
  <joint name="base_to_base_inertia" type="fixed">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="base"/>
    <child link="base_inertia"/>
  </joint>

  <link name="battery">
    <!-- battery (section 1.4), frame at the base origin -->
    <inertial>
      <origin xyz="-0.00067 0.00023 -0.02212" rpy="0 0 0"/>
      <mass value="5.51206"/>
      <inertia ixx="0.00745533705" ixy="-0.00016412238" ixz="7.454512e-5" iyy="0.07199300212" iyz="-1.31605e-6" izz="0.07459357231"/>
    </inertial>
  </link>
  <joint name="base_to_battery" type="fixed">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="base"/>
    <child link="battery"/>
  </joint>

  <!-- trunk_extras lumps the small shells and sensors of section 1.4 "Other masses":
         top_shell 0.32381 + bottom_shell 0.73783 + face_front/face_rear 2 x 0.48634 + face shells 2 x 0.1369
         + 4 depth cameras 4 x 0.06355 + left/right depth cameras 2 x 0.11196 + docking_socket 0.21905
         + hbc_receiver 0.60727 + lidar 0.9017  =  4.51426 kg (listed values).
       The mass, COM and inertia below are derived so that base + base_inertia + battery + trunk_extras
       + 4 HAA drive housings reproduce the section-1.4 "Lumped rigid bodies" base row exactly
       (26.3631 kg, COM (-0.01645, 0.00068, -0.01195), inertia about COM); the residual mass is 4.51431 kg,
       which agrees with the item sum above to 0.05 g. Principal moments ~(0.047, 0.383, 0.398) kg m^2. -->
  <link name="trunk_extras">
    <inertial>
      <origin xyz="-0.055868 0.000519 0.037558" rpy="0 0 0"/>
      <mass value="4.51431"/>
      <inertia ixx="0.0519326" ixy="0.0041998" ixz="0.0391215" iyy="0.3977747" iyz="-0.0003612" izz="0.3785248"/>
    </inertial>
  </link>
  <joint name="base_to_trunk_extras" type="fixed">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="base"/>
    <child link="trunk_extras"/>
  </joint>

  <!-- ============================== leg LF ============================== -->
  <!-- LF (front, left). Frames/axes per sections 1.2-1.3; inertials of base-aligned links mirrored from LF (x for hind, y for right); drive housings use the same inertial in their own frame. -->
  <link name="LF_HAA_drive">
    <!-- HAA drive housing, rigidly on the trunk -->
    <inertial>
      <origin xyz="-0.05783 -0.00014 0.00036" rpy="0 0 0"/>
      <mass value="2.01511"/>
      <inertia ixx="0.0033251482" ixy="2.567315e-5" ixz="2.599963e-5" iyy="0.00318377804" iyz="9.462185e-5" izz="0.00355095312"/>
    </inertial>
    <collision name="LF_HAA_housing">
      <origin xyz="-0.0687 -0.02825 0" rpy="0 1.5707963267949 0"/>
      <geometry><cylinder radius="0.089" length="0.1482"/></geometry>
    </collision>
  </link>
  <joint name="base_LF_HAA_drive" type="fixed">
    <origin xyz="0.304 0.109 0" rpy="0 0 0"/>
    <parent link="base"/>
    <child link="LF_HAA_drive"/>
  </joint>
  <link name="LF_HIP">
    <!-- dummy -->
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.001"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/>
    </inertial>
  </link>
  <joint name="LF_HAA" type="revolute">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="LF_HAA_drive"/>
    <child link="LF_HIP"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.7853985" upper="0.6108655" effort="80" velocity="8.5"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <link name="LF_hip_fixed">
    <inertial>
      <origin xyz="0.03505 -0.00125 0" rpy="0 0 0"/>
      <mass value="0.36386"/>
      <inertia ixx="0.00023646957" ixy="3.45771e-6" ixz="1.268e-8" iyy="0.00055386457" iyz="1.811e-8" izz="0.00043888609"/>
    </inertial>
  </link>
  <joint name="LF_HIP_LF_hip_fixed" type="fixed">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="LF_HIP"/>
    <child link="LF_hip_fixed"/>
  </joint>
  <link name="LF_HFE_output">
    <!-- dummy -->
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.001"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/>
    </inertial>
  </link>
  <joint name="LF_hip_fixed_LF_HFE_output" type="fixed">
    <origin xyz="0.069 0.006 0" rpy="0 0 -1.5707963267948966"/>
    <parent link="LF_hip_fixed"/>
    <child link="LF_HFE_output"/>
  </joint>
  <link name="LF_THIGH">
    <!-- dummy -->
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.001"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/>
    </inertial>
  </link>
  <joint name="LF_HFE" type="revolute">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="LF_HFE_output"/>
    <child link="LF_THIGH"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-9.42478" upper="9.42478" effort="80" velocity="8.5"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <link name="LF_HFE_drive">
    <!-- HFE drive housing (moves with the thigh) -->
    <inertial>
      <origin xyz="-0.05783 -0.00014 0.00036" rpy="0 0 0"/>
      <mass value="2.01511"/>
      <inertia ixx="0.0033251482" ixy="2.567315e-5" ixz="2.599963e-5" iyy="0.00318377804" iyz="9.462185e-5" izz="0.00355095312"/>
    </inertial>
    <collision name="LF_HFE_housing">
      <origin xyz="-0.0595 0 0" rpy="-1.5707963267949 0 1.5707963267949"/>
      <geometry><cylinder radius="0.05375" length="0.119"/></geometry>
    </collision>
  </link>
  <joint name="LF_THIGH_to_LF_HFE_drive" type="fixed">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="LF_THIGH"/>
    <child link="LF_HFE_drive"/>
  </joint>
  <link name="LF_thigh_fixed">
    <inertial>
      <origin xyz="-0.00041 0.09155 -0.13317" rpy="0 0 0"/>
      <mass value="1.10098"/>
      <inertia ixx="0.01541669135" ixy="0.00021116021" ixz="0.00031942961" iyy="0.01630081575" iyz="0.00143783119" izz="0.00258410631"/>
    </inertial>
    <collision name="LF_thigh_top">
      <origin xyz="0 0.1052 0" rpy="-1.5707963267949 0 0"/>
      <geometry><cylinder radius="0.07" length="0.08313"/></geometry>
    </collision>
    <collision name="LF_thigh_box">
      <origin xyz="0 0.09513 -0.1425" rpy="0 0 0"/>
      <geometry><box size="0.093 0.063 0.285"/></geometry>
    </collision>
    <collision name="LF_thigh_bottom">
      <origin xyz="0 0.08507 -0.285" rpy="-1.5707963267949 0 0"/>
      <geometry><cylinder radius="0.07" length="0.08313"/></geometry>
    </collision>
  </link>
  <joint name="LF_HFE_drive_LF_thigh_fixed" type="fixed">
    <origin xyz="0 0 0" rpy="0 0 1.5707963267948966"/>
    <parent link="LF_HFE_drive"/>
    <child link="LF_thigh_fixed"/>
  </joint>
  <link name="LF_KFE_drive">
    <!-- KFE drive housing at the knee (moves with the thigh) -->
    <inertial>
      <origin xyz="-0.05783 -0.00014 0.00036" rpy="0 0 0"/>
      <mass value="2.01511"/>
      <inertia ixx="0.0033251482" ixy="2.567315e-5" ixz="2.599963e-5" iyy="0.00318377804" iyz="9.462185e-5" izz="0.00355095312"/>
    </inertial>
    <collision name="LF_KFE_housing">
      <origin xyz="-0.0595 0 0" rpy="-1.5707963267949 0 -1.5707963267949"/>
      <geometry><cylinder radius="0.05375" length="0.119"/></geometry>
    </collision>
  </link>
  <joint name="LF_thigh_fixed_LF_KFE_drive" type="fixed">
    <origin xyz="0 0.1805 -0.285" rpy="0 0 1.5707963267948966"/>
    <parent link="LF_thigh_fixed"/>
    <child link="LF_KFE_drive"/>
  </joint>
  <link name="LF_SHANK">
    <!-- knee colliders (knee contact = contact on this link's colliders) -->
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.001"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/>
    </inertial>
    <collision name="LF_knee">
      <origin xyz="0 0 0" rpy="-1.5707963267949 0 -1.5707963267949"/>
      <geometry><cylinder radius="0.071" length="0.05732"/></geometry>
    </collision>
    <collision name="LF_shank_box">
      <origin xyz="0 -0.06642 0" rpy="0 0 -1.5707963267949"/>
      <geometry><box size="0.13283 0.05732 0.08302"/></geometry>
    </collision>
  </link>
  <joint name="LF_KFE" type="revolute">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="LF_KFE_drive"/>
    <child link="LF_SHANK"/>
    <axis xyz="1 0 0"/>
    <limit lower="-9.42478" upper="9.42478" effort="80" velocity="8.5"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <link name="LF_shank_fixed">
    <inertial>
      <origin xyz="0.02186 0.00895 0.00042" rpy="0 0 0"/>
      <mass value="0.49854"/>
      <inertia ixx="0.00054939614" ixy="2.147115e-5" ixz="1.687902e-5" iyy="0.00166971314" iyz="1.71584e-6" izz="0.00127258622"/>
    </inertial>
    <collision name="LF_shin">
      <origin xyz="0.1 0.00536 -0.16422" rpy="0 0 0"/>
      <geometry><cylinder radius="0.0175" length="0.39572"/></geometry>
    </collision>
  </link>
  <joint name="LF_shank_LF_shank_fixed" type="fixed">
    <origin xyz="0 0 0" rpy="0 0 -1.5707963267948966"/>
    <parent link="LF_SHANK"/>
    <child link="LF_shank_fixed"/>
  </joint>
  <link name="LF_FOOT">
    <!-- frame at the sole, ~1 mm above the lowest point of the sphere -->
    <inertial>
      <origin xyz="0 -0.01559 0.15004" rpy="0 0 0"/>
      <mass value="0.29644"/>
      <inertia ixx="0.00514263169" ixy="1.46e-9" ixz="6.85e-9" iyy="0.0051315957" iyz="0.00016323086" izz="0.00011890148"/>
    </inertial>
    <collision name="LF_foot">
      <origin xyz="0 -0.00814 0.03038" rpy="0 0 0"/>
      <geometry><sphere radius="0.031455"/></geometry>
    </collision>
  </link>
  <joint name="LF_shank_fixed_LF_FOOT" type="fixed">
    <origin xyz="0.1 0.02225 -0.39246" rpy="0 0 0"/>
    <parent link="LF_shank_fixed"/>
    <child link="LF_FOOT"/>
  </joint>

  <!-- ============================== leg RF ============================== -->
  <!-- RF (front, right). Frames/axes per sections 1.2-1.3; inertials of base-aligned links mirrored from LF (x for hind, y for right); drive housings use the same inertial in their own frame. -->
  <link name="RF_HAA_drive">
    <!-- HAA drive housing, rigidly on the trunk -->
    <inertial>
      <origin xyz="-0.05783 -0.00014 0.00036" rpy="0 0 0"/>
      <mass value="2.01511"/>
      <inertia ixx="0.0033251482" ixy="2.567315e-5" ixz="2.599963e-5" iyy="0.00318377804" iyz="9.462185e-5" izz="0.00355095312"/>
    </inertial>
    <collision name="RF_HAA_housing">
      <origin xyz="-0.0687 0.02825 0" rpy="0 1.5707963267949 0"/>
      <geometry><cylinder radius="0.089" length="0.1482"/></geometry>
    </collision>
  </link>
  <joint name="base_RF_HAA_drive" type="fixed">
    <origin xyz="0.304 -0.109 0" rpy="0 0 0"/>
    <parent link="base"/>
    <child link="RF_HAA_drive"/>
  </joint>
  <link name="RF_HIP">
    <!-- dummy -->
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.001"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/>
    </inertial>
  </link>
  <joint name="RF_HAA" type="revolute">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="RF_HAA_drive"/>
    <child link="RF_HIP"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.6108655" upper="0.7853985" effort="80" velocity="8.5"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <link name="RF_hip_fixed">
    <inertial>
      <origin xyz="0.03505 0.00125 0" rpy="0 0 0"/>
      <mass value="0.36386"/>
      <inertia ixx="0.00023646957" ixy="-3.45771e-6" ixz="1.268e-8" iyy="0.00055386457" iyz="-1.811e-8" izz="0.00043888609"/>
    </inertial>
  </link>
  <joint name="RF_HIP_RF_hip_fixed" type="fixed">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="RF_HIP"/>
    <child link="RF_hip_fixed"/>
  </joint>
  <link name="RF_HFE_output">
    <!-- dummy -->
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.001"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/>
    </inertial>
  </link>
  <joint name="RF_hip_fixed_RF_HFE_output" type="fixed">
    <origin xyz="0.069 -0.006 0" rpy="0 0 1.5707963267948966"/>
    <parent link="RF_hip_fixed"/>
    <child link="RF_HFE_output"/>
  </joint>
  <link name="RF_THIGH">
    <!-- dummy -->
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.001"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/>
    </inertial>
  </link>
  <joint name="RF_HFE" type="revolute">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="RF_HFE_output"/>
    <child link="RF_THIGH"/>
    <axis xyz="1 0 0"/>
    <limit lower="-9.42478" upper="9.42478" effort="80" velocity="8.5"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <link name="RF_HFE_drive">
    <!-- HFE drive housing (moves with the thigh) -->
    <inertial>
      <origin xyz="-0.05783 -0.00014 0.00036" rpy="0 0 0"/>
      <mass value="2.01511"/>
      <inertia ixx="0.0033251482" ixy="2.567315e-5" ixz="2.599963e-5" iyy="0.00318377804" iyz="9.462185e-5" izz="0.00355095312"/>
    </inertial>
    <collision name="RF_HFE_housing">
      <origin xyz="-0.0595 0 0" rpy="-1.5707963267949 0 -1.5707963267949"/>
      <geometry><cylinder radius="0.05375" length="0.119"/></geometry>
    </collision>
  </link>
  <joint name="RF_THIGH_to_RF_HFE_drive" type="fixed">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="RF_THIGH"/>
    <child link="RF_HFE_drive"/>
  </joint>
  <link name="RF_thigh_fixed">
    <inertial>
      <origin xyz="-0.00041 -0.09155 -0.13317" rpy="0 0 0"/>
      <mass value="1.10098"/>
      <inertia ixx="0.01541669135" ixy="-0.00021116021" ixz="0.00031942961" iyy="0.01630081575" iyz="-0.00143783119" izz="0.00258410631"/>
    </inertial>
    <collision name="RF_thigh_top">
      <origin xyz="0 -0.1052 0" rpy="-1.5707963267949 0 0"/>
      <geometry><cylinder radius="0.07" length="0.08313"/></geometry>
    </collision>
    <collision name="RF_thigh_box">
      <origin xyz="0 -0.09513 -0.1425" rpy="0 0 0"/>
      <geometry><box size="0.093 0.063 0.285"/></geometry>
    </collision>
    <collision name="RF_thigh_bottom">
      <origin xyz="0 -0.08507 -0.285" rpy="-1.5707963267949 0 0"/>
      <geometry><cylinder radius="0.07" length="0.08313"/></geometry>
    </collision>
  </link>
  <joint name="RF_HFE_drive_RF_thigh_fixed" type="fixed">
    <origin xyz="0 0 0" rpy="0 0 -1.5707963267948966"/>
    <parent link="RF_HFE_drive"/>
    <child link="RF_thigh_fixed"/>
  </joint>
  <link name="RF_KFE_drive">
    <!-- KFE drive housing at the knee (moves with the thigh) -->
    <inertial>
      <origin xyz="-0.05783 -0.00014 0.00036" rpy="0 0 0"/>
      <mass value="2.01511"/>
      <inertia ixx="0.0033251482" ixy="2.567315e-5" ixz="2.599963e-5" iyy="0.00318377804" iyz="9.462185e-5" izz="0.00355095312"/>
    </inertial>
    <collision name="RF_KFE_housing">
      <origin xyz="-0.0595 0 0" rpy="-1.5707963267949 0 1.5707963267949"/>
      <geometry><cylinder radius="0.05375" length="0.119"/></geometry>
    </collision>
  </link>
  <joint name="RF_thigh_fixed_RF_KFE_drive" type="fixed">
    <origin xyz="0 -0.1805 -0.285" rpy="0 0 -1.5707963267948966"/>
    <parent link="RF_thigh_fixed"/>
    <child link="RF_KFE_drive"/>
  </joint>
  <link name="RF_SHANK">
    <!-- knee colliders (knee contact = contact on this link's colliders) -->
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.001"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/>
    </inertial>
    <collision name="RF_knee">
      <origin xyz="0 0 0" rpy="-1.5707963267949 0 1.5707963267949"/>
      <geometry><cylinder radius="0.071" length="0.05732"/></geometry>
    </collision>
    <collision name="RF_shank_box">
      <origin xyz="0 0.06642 0" rpy="0 0 1.5707963267949"/>
      <geometry><box size="0.13283 0.05732 0.08302"/></geometry>
    </collision>
  </link>
  <joint name="RF_KFE" type="revolute">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="RF_KFE_drive"/>
    <child link="RF_SHANK"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-9.42478" upper="9.42478" effort="80" velocity="8.5"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <link name="RF_shank_fixed">
    <inertial>
      <origin xyz="0.02186 -0.00895 0.00042" rpy="0 0 0"/>
      <mass value="0.49854"/>
      <inertia ixx="0.00054939614" ixy="-2.147115e-5" ixz="1.687902e-5" iyy="0.00166971314" iyz="-1.71584e-6" izz="0.00127258622"/>
    </inertial>
    <collision name="RF_shin">
      <origin xyz="0.1 -0.00536 -0.16422" rpy="0 0 0"/>
      <geometry><cylinder radius="0.0175" length="0.39572"/></geometry>
    </collision>
  </link>
  <joint name="RF_shank_RF_shank_fixed" type="fixed">
    <origin xyz="0 0 0" rpy="0 0 1.5707963267948966"/>
    <parent link="RF_SHANK"/>
    <child link="RF_shank_fixed"/>
  </joint>
  <link name="RF_FOOT">
    <!-- frame at the sole, ~1 mm above the lowest point of the sphere -->
    <inertial>
      <origin xyz="0 0.01559 0.15004" rpy="0 0 0"/>
      <mass value="0.29644"/>
      <inertia ixx="0.00514263169" ixy="-1.46e-9" ixz="6.85e-9" iyy="0.0051315957" iyz="-0.00016323086" izz="0.00011890148"/>
    </inertial>
    <collision name="RF_foot">
      <origin xyz="0 0.00814 0.03038" rpy="0 0 0"/>
      <geometry><sphere radius="0.031455"/></geometry>
    </collision>
  </link>
  <joint name="RF_shank_fixed_RF_FOOT" type="fixed">
    <origin xyz="0.1 -0.02225 -0.39246" rpy="0 0 0"/>
    <parent link="RF_shank_fixed"/>
    <child link="RF_FOOT"/>
  </joint>

  <!-- ============================== leg LH ============================== -->
  <!-- LH (hind, left). Frames/axes per sections 1.2-1.3; inertials of base-aligned links mirrored from LF (x for hind, y for right); drive housings use the same inertial in their own frame. -->
  <link name="LH_HAA_drive">
    <!-- HAA drive housing, rigidly on the trunk -->
    <inertial>
      <origin xyz="-0.05783 -0.00014 0.00036" rpy="0 0 0"/>
      <mass value="2.01511"/>
      <inertia ixx="0.0033251482" ixy="2.567315e-5" ixz="2.599963e-5" iyy="0.00318377804" iyz="9.462185e-5" izz="0.00355095312"/>
    </inertial>
    <collision name="LH_HAA_housing">
      <origin xyz="-0.0687 0.02825 0" rpy="0 1.5707963267949 3.14159265358979"/>
      <geometry><cylinder radius="0.089" length="0.1482"/></geometry>
    </collision>
  </link>
  <joint name="base_LH_HAA_drive" type="fixed">
    <origin xyz="-0.304 0.109 0" rpy="0 0 -3.1415926535897931"/>
    <parent link="base"/>
    <child link="LH_HAA_drive"/>
  </joint>
  <link name="LH_HIP">
    <!-- dummy -->
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.001"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/>
    </inertial>
  </link>
  <joint name="LH_HAA" type="revolute">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="LH_HAA_drive"/>
    <child link="LH_HIP"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-0.7853985" upper="0.6108655" effort="80" velocity="8.5"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <link name="LH_hip_fixed">
    <inertial>
      <origin xyz="-0.03505 -0.00125 0" rpy="0 0 0"/>
      <mass value="0.36386"/>
      <inertia ixx="0.00023646957" ixy="-3.45771e-6" ixz="-1.268e-8" iyy="0.00055386457" iyz="1.811e-8" izz="0.00043888609"/>
    </inertial>
  </link>
  <joint name="LH_HIP_LH_hip_fixed" type="fixed">
    <origin xyz="0 0 0" rpy="0 0 -3.1415926535897931"/>
    <parent link="LH_HIP"/>
    <child link="LH_hip_fixed"/>
  </joint>
  <link name="LH_HFE_output">
    <!-- dummy -->
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.001"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/>
    </inertial>
  </link>
  <joint name="LH_hip_fixed_LH_HFE_output" type="fixed">
    <origin xyz="-0.069 0.006 0" rpy="0 0 -1.5707963267948966"/>
    <parent link="LH_hip_fixed"/>
    <child link="LH_HFE_output"/>
  </joint>
  <link name="LH_THIGH">
    <!-- dummy -->
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.001"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/>
    </inertial>
  </link>
  <joint name="LH_HFE" type="revolute">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="LH_HFE_output"/>
    <child link="LH_THIGH"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-9.42478" upper="9.42478" effort="80" velocity="8.5"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <link name="LH_HFE_drive">
    <!-- HFE drive housing (moves with the thigh) -->
    <inertial>
      <origin xyz="-0.05783 -0.00014 0.00036" rpy="0 0 0"/>
      <mass value="2.01511"/>
      <inertia ixx="0.0033251482" ixy="2.567315e-5" ixz="2.599963e-5" iyy="0.00318377804" iyz="9.462185e-5" izz="0.00355095312"/>
    </inertial>
    <collision name="LH_HFE_housing">
      <origin xyz="-0.0595 0 0" rpy="-1.5707963267949 0 1.5707963267949"/>
      <geometry><cylinder radius="0.05375" length="0.119"/></geometry>
    </collision>
  </link>
  <joint name="LH_THIGH_to_LH_HFE_drive" type="fixed">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="LH_THIGH"/>
    <child link="LH_HFE_drive"/>
  </joint>
  <link name="LH_thigh_fixed">
    <inertial>
      <origin xyz="0.00041 0.09155 -0.13317" rpy="0 0 0"/>
      <mass value="1.10098"/>
      <inertia ixx="0.01541669135" ixy="-0.00021116021" ixz="-0.00031942961" iyy="0.01630081575" iyz="0.00143783119" izz="0.00258410631"/>
    </inertial>
    <collision name="LH_thigh_top">
      <origin xyz="0 0.1052 0" rpy="-1.5707963267949 0 0"/>
      <geometry><cylinder radius="0.07" length="0.08313"/></geometry>
    </collision>
    <collision name="LH_thigh_box">
      <origin xyz="0 0.09513 -0.1425" rpy="0 0 0"/>
      <geometry><box size="0.093 0.063 0.285"/></geometry>
    </collision>
    <collision name="LH_thigh_bottom">
      <origin xyz="0 0.08507 -0.285" rpy="-1.5707963267949 0 0"/>
      <geometry><cylinder radius="0.07" length="0.08313"/></geometry>
    </collision>
  </link>
  <joint name="LH_HFE_drive_LH_thigh_fixed" type="fixed">
    <origin xyz="0 0 0" rpy="0 0 1.5707963267948966"/>
    <parent link="LH_HFE_drive"/>
    <child link="LH_thigh_fixed"/>
  </joint>
  <link name="LH_KFE_drive">
    <!-- KFE drive housing at the knee (moves with the thigh) -->
    <inertial>
      <origin xyz="-0.05783 -0.00014 0.00036" rpy="0 0 0"/>
      <mass value="2.01511"/>
      <inertia ixx="0.0033251482" ixy="2.567315e-5" ixz="2.599963e-5" iyy="0.00318377804" iyz="9.462185e-5" izz="0.00355095312"/>
    </inertial>
    <collision name="LH_KFE_housing">
      <origin xyz="-0.0595 0 0" rpy="-1.5707963267949 0 -1.5707963267949"/>
      <geometry><cylinder radius="0.05375" length="0.119"/></geometry>
    </collision>
  </link>
  <joint name="LH_thigh_fixed_LH_KFE_drive" type="fixed">
    <origin xyz="0 0.1805 -0.285" rpy="0 0 1.5707963267948966"/>
    <parent link="LH_thigh_fixed"/>
    <child link="LH_KFE_drive"/>
  </joint>
  <link name="LH_SHANK">
    <!-- knee colliders (knee contact = contact on this link's colliders) -->
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.001"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/>
    </inertial>
    <collision name="LH_knee">
      <origin xyz="0 0 0" rpy="-1.5707963267949 0 -1.5707963267949"/>
      <geometry><cylinder radius="0.071" length="0.05732"/></geometry>
    </collision>
    <collision name="LH_shank_box">
      <origin xyz="0 0.06642 0" rpy="0 0 -1.5707963267949"/>
      <geometry><box size="0.13283 0.05732 0.08302"/></geometry>
    </collision>
  </link>
  <joint name="LH_KFE" type="revolute">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="LH_KFE_drive"/>
    <child link="LH_SHANK"/>
    <axis xyz="1 0 0"/>
    <limit lower="-9.42478" upper="9.42478" effort="80" velocity="8.5"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <link name="LH_shank_fixed">
    <inertial>
      <origin xyz="-0.02186 0.00895 0.00042" rpy="0 0 0"/>
      <mass value="0.49854"/>
      <inertia ixx="0.00054939614" ixy="-2.147115e-5" ixz="-1.687902e-5" iyy="0.00166971314" iyz="1.71584e-6" izz="0.00127258622"/>
    </inertial>
    <collision name="LH_shin">
      <origin xyz="-0.1 0.00536 -0.16422" rpy="0 0 0"/>
      <geometry><cylinder radius="0.0175" length="0.39572"/></geometry>
    </collision>
  </link>
  <joint name="LH_shank_LH_shank_fixed" type="fixed">
    <origin xyz="0 0 0" rpy="0 0 -1.5707963267948966"/>
    <parent link="LH_SHANK"/>
    <child link="LH_shank_fixed"/>
  </joint>
  <link name="LH_FOOT">
    <!-- frame at the sole, ~1 mm above the lowest point of the sphere -->
    <inertial>
      <origin xyz="0 -0.01559 0.15004" rpy="0 0 0"/>
      <mass value="0.29644"/>
      <inertia ixx="0.00514263169" ixy="-1.46e-9" ixz="-6.85e-9" iyy="0.0051315957" iyz="0.00016323086" izz="0.00011890148"/>
    </inertial>
    <collision name="LH_foot">
      <origin xyz="0 -0.00814 0.03038" rpy="0 0 0"/>
      <geometry><sphere radius="0.031455"/></geometry>
    </collision>
  </link>
  <joint name="LH_shank_fixed_LH_FOOT" type="fixed">
    <origin xyz="-0.1 0.02225 -0.39246" rpy="0 0 0"/>
    <parent link="LH_shank_fixed"/>
    <child link="LH_FOOT"/>
  </joint>

  <!-- ============================== leg RH ============================== -->
  <!-- RH (hind, right). Frames/axes per sections 1.2-1.3; inertials of base-aligned links mirrored from LF (x for hind, y for right); drive housings use the same inertial in their own frame. -->
  <link name="RH_HAA_drive">
    <!-- HAA drive housing, rigidly on the trunk -->
    <inertial>
      <origin xyz="-0.05783 -0.00014 0.00036" rpy="0 0 0"/>
      <mass value="2.01511"/>
      <inertia ixx="0.0033251482" ixy="2.567315e-5" ixz="2.599963e-5" iyy="0.00318377804" iyz="9.462185e-5" izz="0.00355095312"/>
    </inertial>
    <collision name="RH_HAA_housing">
      <origin xyz="-0.0687 -0.02825 0" rpy="0 1.5707963267949 3.14159265358979"/>
      <geometry><cylinder radius="0.089" length="0.1482"/></geometry>
    </collision>
  </link>
  <joint name="base_RH_HAA_drive" type="fixed">
    <origin xyz="-0.304 -0.109 0" rpy="0 0 -3.1415926535897931"/>
    <parent link="base"/>
    <child link="RH_HAA_drive"/>
  </joint>
  <link name="RH_HIP">
    <!-- dummy -->
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.001"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/>
    </inertial>
  </link>
  <joint name="RH_HAA" type="revolute">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="RH_HAA_drive"/>
    <child link="RH_HIP"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-0.6108655" upper="0.7853985" effort="80" velocity="8.5"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <link name="RH_hip_fixed">
    <inertial>
      <origin xyz="-0.03505 0.00125 0" rpy="0 0 0"/>
      <mass value="0.36386"/>
      <inertia ixx="0.00023646957" ixy="3.45771e-6" ixz="-1.268e-8" iyy="0.00055386457" iyz="-1.811e-8" izz="0.00043888609"/>
    </inertial>
  </link>
  <joint name="RH_HIP_RH_hip_fixed" type="fixed">
    <origin xyz="0 0 0" rpy="0 0 -3.1415926535897931"/>
    <parent link="RH_HIP"/>
    <child link="RH_hip_fixed"/>
  </joint>
  <link name="RH_HFE_output">
    <!-- dummy -->
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.001"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/>
    </inertial>
  </link>
  <joint name="RH_hip_fixed_RH_HFE_output" type="fixed">
    <origin xyz="-0.069 -0.006 0" rpy="0 0 1.5707963267948966"/>
    <parent link="RH_hip_fixed"/>
    <child link="RH_HFE_output"/>
  </joint>
  <link name="RH_THIGH">
    <!-- dummy -->
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.001"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/>
    </inertial>
  </link>
  <joint name="RH_HFE" type="revolute">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="RH_HFE_output"/>
    <child link="RH_THIGH"/>
    <axis xyz="1 0 0"/>
    <limit lower="-9.42478" upper="9.42478" effort="80" velocity="8.5"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <link name="RH_HFE_drive">
    <!-- HFE drive housing (moves with the thigh) -->
    <inertial>
      <origin xyz="-0.05783 -0.00014 0.00036" rpy="0 0 0"/>
      <mass value="2.01511"/>
      <inertia ixx="0.0033251482" ixy="2.567315e-5" ixz="2.599963e-5" iyy="0.00318377804" iyz="9.462185e-5" izz="0.00355095312"/>
    </inertial>
    <collision name="RH_HFE_housing">
      <origin xyz="-0.0595 0 0" rpy="-1.5707963267949 0 -1.5707963267949"/>
      <geometry><cylinder radius="0.05375" length="0.119"/></geometry>
    </collision>
  </link>
  <joint name="RH_THIGH_to_RH_HFE_drive" type="fixed">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="RH_THIGH"/>
    <child link="RH_HFE_drive"/>
  </joint>
  <link name="RH_thigh_fixed">
    <inertial>
      <origin xyz="0.00041 -0.09155 -0.13317" rpy="0 0 0"/>
      <mass value="1.10098"/>
      <inertia ixx="0.01541669135" ixy="0.00021116021" ixz="-0.00031942961" iyy="0.01630081575" iyz="-0.00143783119" izz="0.00258410631"/>
    </inertial>
    <collision name="RH_thigh_top">
      <origin xyz="0 -0.1052 0" rpy="-1.5707963267949 0 0"/>
      <geometry><cylinder radius="0.07" length="0.08313"/></geometry>
    </collision>
    <collision name="RH_thigh_box">
      <origin xyz="0 -0.09513 -0.1425" rpy="0 0 0"/>
      <geometry><box size="0.093 0.063 0.285"/></geometry>
    </collision>
    <collision name="RH_thigh_bottom">
      <origin xyz="0 -0.08507 -0.285" rpy="-1.5707963267949 0 0"/>
      <geometry><cylinder radius="0.07" length="0.08313"/></geometry>
    </collision>
  </link>
  <joint name="RH_HFE_drive_RH_thigh_fixed" type="fixed">
    <origin xyz="0 0 0" rpy="0 0 -1.5707963267948966"/>
    <parent link="RH_HFE_drive"/>
    <child link="RH_thigh_fixed"/>
  </joint>
  <link name="RH_KFE_drive">
    <!-- KFE drive housing at the knee (moves with the thigh) -->
    <inertial>
      <origin xyz="-0.05783 -0.00014 0.00036" rpy="0 0 0"/>
      <mass value="2.01511"/>
      <inertia ixx="0.0033251482" ixy="2.567315e-5" ixz="2.599963e-5" iyy="0.00318377804" iyz="9.462185e-5" izz="0.00355095312"/>
    </inertial>
    <collision name="RH_KFE_housing">
      <origin xyz="-0.0595 0 0" rpy="-1.5707963267949 0 1.5707963267949"/>
      <geometry><cylinder radius="0.05375" length="0.119"/></geometry>
    </collision>
  </link>
  <joint name="RH_thigh_fixed_RH_KFE_drive" type="fixed">
    <origin xyz="0 -0.1805 -0.285" rpy="0 0 -1.5707963267948966"/>
    <parent link="RH_thigh_fixed"/>
    <child link="RH_KFE_drive"/>
  </joint>
  <link name="RH_SHANK">
    <!-- knee colliders (knee contact = contact on this link's colliders) -->
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.001"/>
      <inertia ixx="1e-6" ixy="0" ixz="0" iyy="1e-6" iyz="0" izz="1e-6"/>
    </inertial>
    <collision name="RH_knee">
      <origin xyz="0 0 0" rpy="-1.5707963267949 0 1.5707963267949"/>
      <geometry><cylinder radius="0.071" length="0.05732"/></geometry>
    </collision>
    <collision name="RH_shank_box">
      <origin xyz="0 -0.06642 0" rpy="0 0 1.5707963267949"/>
      <geometry><box size="0.13283 0.05732 0.08302"/></geometry>
    </collision>
  </link>
  <joint name="RH_KFE" type="revolute">
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <parent link="RH_KFE_drive"/>
    <child link="RH_SHANK"/>
    <axis xyz="-1 0 0"/>
    <limit lower="-9.42478" upper="9.42478" effort="80" velocity="8.5"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <link name="RH_shank_fixed">
    <inertial>
      <origin xyz="-0.02186 -0.00895 0.00042" rpy="0 0 0"/>
      <mass value="0.49854"/>
      <inertia ixx="0.00054939614" ixy="2.147115e-5" ixz="-1.687902e-5" iyy="0.00166971314" iyz="-1.71584e-6" izz="0.00127258622"/>
    </inertial>
    <collision name="RH_shin">
      <origin xyz="-0.1 -0.00536 -0.16422" rpy="0 0 0"/>
      <geometry><cylinder radius="0.0175" length="0.39572"/></geometry>
    </collision>
  </link>
  <joint name="RH_shank_RH_shank_fixed" type="fixed">
    <origin xyz="0 0 0" rpy="0 0 1.5707963267948966"/>
    <parent link="RH_SHANK"/>
    <child link="RH_shank_fixed"/>
  </joint>
  <link name="RH_FOOT">
    <!-- frame at the sole, ~1 mm above the lowest point of the sphere -->
    <inertial>
      <origin xyz="0 0.01559 0.15004" rpy="0 0 0"/>
      <mass value="0.29644"/>
      <inertia ixx="0.00514263169" ixy="1.46e-9" ixz="-6.85e-9" iyy="0.0051315957" iyz="-0.00016323086" izz="0.00011890148"/>
    </inertial>
    <collision name="RH_foot">
      <origin xyz="0 0.00814 0.03038" rpy="0 0 0"/>
      <geometry><sphere radius="0.031455"/></geometry>
    </collision>
  </link>
  <joint name="RH_shank_fixed_RH_FOOT" type="fixed">
    <origin xyz="-0.1 -0.02225 -0.39246" rpy="0 0 0"/>
    <parent link="RH_shank_fixed"/>
    <child link="RH_FOOT"/>
  </joint>

  <!-- ============================== arm (DynaArm, arowana4 geometry) ============================== -->
  <!-- Arm mount (not public, section 2.6; chosen for this project): dynaarm_base at xyz (0.20, 0, 0.224),
       rpy (0, 0, 0) in the base frame.
       Position: x = 0.20 puts the arm on the front half of the trunk top, near the old payload mount
       (0.1425, 0, 0.092) and the owl_mount (0.1825, 0, 0.125), so the 9.165 kg arm sits ahead of the trunk
       COM and its reach starts over the front of the robot. z: the body_top frame (0, 0, 0.144) is the top face
       of the trunk collision box. The arowana4 arm-base frame is the TOP of the arm's base housing: its
       collision cylinder spans z = -0.08 .. 0 and its COM is at z = -0.037 in that frame (section 2.2), and
       Duatic's own standalone description lifts the base 0.085 m above the world for the same reason. So the
       frame is placed 0.08 m above body_top (0.144 + 0.08 = 0.224): the housing rests on the trunk instead of
       being buried inside the trunk box.
       Yaw 0 (no 180 deg flip): in the arowana4 chain (section 2.2) SH_FLE and EL_FLE both rotate about +y of
       the arm base, and a positive rotation about +y turns +z toward +x. With yaw 0 a positive SH_FLE therefore
       tilts the upper arm forward (+x of the robot), and the elbow, whose range is [-0.05, pi], can only fold
       the forearm toward +x relative to the upper arm. Elbow-up reaching over the front of the robot is then
       inside the joint limits, and the ALMA default (SH_FLE -0.7, EL_FLE 1.4) has the upper arm leaning back
       over the trunk and the forearm leaning forward, with the flange raised just ahead of the mount.
       With yaw pi the arm could reach forward only elbow-down, through the trunk. The third-party Isaac Lab
       scene in section 2.6 yaws the arm by 180 deg; that matches the baracuda12 chain, which is the x-mirror
       of arowana4 (its SH_FLE/EL_FLE axes are -y and its forearm offset is +x), so it is consistent with yaw 0
       here. -->
  <link name="dynaarm_base">
    <!-- arm base; its frame is the top of the base housing -->
    <inertial>
      <origin xyz="8.2e-6 -0.0003109 -0.036739" rpy="0 0 0"/>
      <mass value="1.894"/>
      <inertia ixx="0.0027673" ixy="3.93e-7" ixz="-1.5e-7" iyy="0.0028952" iyz="2.532e-5" izz="0.003139"/>
    </inertial>
    <collision name="arm_base">
      <origin xyz="0 0 -0.04" rpy="0 0 0"/>
      <geometry><cylinder radius="0.06" length="0.08"/></geometry>
    </collision>
  </link>
  <joint name="arm_mount" type="fixed">
    <origin xyz="0.2 0 0.224" rpy="0 0 0"/>
    <parent link="base"/>
    <child link="dynaarm_base"/>
  </joint>
  <link name="dynaarm_shoulder">
    <inertial>
      <origin xyz="0 0 -0.0017336" rpy="0 0 0"/>
      <mass value="2.644"/>
      <inertia ixx="0.0103012" ixy="-5.085e-5" ixz="0" iyy="0.0030165" iyz="0" izz="0.010099"/>
    </inertial>
    <collision name="arm_shoulder">
      <origin xyz="0 0 0" rpy="1.5707963267949 0 0"/>
      <geometry><cylinder radius="0.05" length="0.24"/></geometry>
    </collision>
  </link>
  <joint name="SH_ROT" type="revolute">
    <origin xyz="0 0 0.06" rpy="0 0 0"/>
    <parent link="dynaarm_base"/>
    <child link="dynaarm_shoulder"/>
    <axis xyz="0 0 1"/>
    <limit lower="-4.71238898038" upper="4.71238898038" effort="40" velocity="4"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <link name="dynaarm_upperarm">
    <inertial>
      <origin xyz="0.21109 2.2e-5 -0.000317" rpy="0 0 0"/>
      <mass value="1.394"/>
      <inertia ixx="0.0011618" ixy="-7.2e-7" ixz="-0.00014045" iyy="0.0460921" iyz="7e-9" izz="0.0462795"/>
    </inertial>
    <collision name="arm_upperarm">
      <origin xyz="0.25 0 0" rpy="1.5707963267949 0 1.5707963267949"/>
      <geometry><cylinder radius="0.05" length="0.4"/></geometry>
    </collision>
  </link>
  <joint name="SH_FLE" type="revolute">
    <origin xyz="0 0 0" rpy="1.5707963267948966 -1.5707963267948966 0"/>
    <parent link="dynaarm_shoulder"/>
    <child link="dynaarm_upperarm"/>
    <axis xyz="0 0 -1"/>
    <limit lower="-1.87079632679" upper="1.87079632679" effort="40" velocity="4"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <link name="dynaarm_elbow">
    <inertial>
      <origin xyz="0.0068 -0.0848 -0.0006" rpy="0 0 0"/>
      <mass value="1.1"/>
      <inertia ixx="0.0013843" ixy="-4.16e-5" ixz="8.5e-6" iyy="0.0007168" iyz="-1.05e-5" izz="0.0011301"/>
    </inertial>
    <collision name="arm_elbow">
      <origin xyz="0.185 -0.0935 0" rpy="0 1.5707963267949 0"/>
      <geometry><cylinder radius="0.047" length="0.46"/></geometry>
    </collision>
  </link>
  <joint name="EL_FLE" type="revolute">
    <origin xyz="0.412 0 0" rpy="3.1415926535897931 0 0"/>
    <parent link="dynaarm_upperarm"/>
    <child link="dynaarm_elbow"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.05" upper="3.14159265359" effort="40" velocity="4"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <link name="dynaarm_forearm">
    <!-- no collider: the elbow-link cylinder covers the forearm (section 2.2) -->
    <inertial>
      <origin xyz="0 0 0.2143" rpy="0 0 0"/>
      <mass value="0.342"/>
      <inertia ixx="0.007" ixy="0" ixz="0" iyy="0.007" iyz="0" izz="0.0064"/>
    </inertial>
  </link>
  <joint name="FA_ROT" type="revolute">
    <origin xyz="0.0325 -0.092 0" rpy="1.5707963267948966 0 1.5707963267948966"/>
    <parent link="dynaarm_elbow"/>
    <child link="dynaarm_forearm"/>
    <axis xyz="0 0 1"/>
    <limit lower="-4.71238898038" upper="4.71238898038" effort="40" velocity="4"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <link name="dynaarm_wrist_1">
    <inertial>
      <origin xyz="0.047 0 0.029" rpy="0 0 0"/>
      <mass value="1.69"/>
      <inertia ixx="0.001672" ixy="0" ixz="0.0001297" iyy="0.004985" iyz="-3.7e-6" izz="0.00521"/>
    </inertial>
    <collision name="arm_wrist_1">
      <origin xyz="0.045 0 0.03" rpy="0 1.5707963267949 0"/>
      <geometry><cylinder radius="0.055" length="0.18"/></geometry>
    </collision>
  </link>
  <joint name="WRIST_1" type="revolute">
    <origin xyz="0 -0.03 0.4118" rpy="0 -1.5707963267948966 -1.5707963267948966"/>
    <parent link="dynaarm_forearm"/>
    <child link="dynaarm_wrist_1"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.57079632679" upper="1.57079632679" effort="40" velocity="4"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <link name="dynaarm_wrist_2">
    <!-- the flange cylinder is added for this project (arowana4 has no wrist_2 collider) so the end effector has a collider -->
    <inertial>
      <origin xyz="0 0 0.0064" rpy="0 0 0"/>
      <mass value="0.1"/>
      <inertia ixx="0.000115" ixy="0" ixz="0" iyy="0.000115" iyz="0" izz="0.000115"/>
    </inertial>
    <collision name="arm_flange">
      <origin xyz="0 0 -0.006" rpy="0 0 0"/>
      <geometry><cylinder radius="0.045" length="0.03"/></geometry>
    </collision>
  </link>
  <joint name="WRIST_2" type="revolute">
    <origin xyz="0.12 0 0.03" rpy="-1.5707963267948966 0 -1.5707963267948966"/>
    <parent link="dynaarm_wrist_1"/>
    <child link="dynaarm_wrist_2"/>
    <axis xyz="0 0 1"/>
    <limit lower="-4.71238898038" upper="4.71238898038" effort="40" velocity="4"/>
    <dynamics damping="0" friction="0"/>
  </joint>
  <link name="ee">
    <!-- end-effector frame = tool flange (section 2.2 flange_fix_joint); virtual flange mass 0.001 kg -->
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="0.001"/>
      <inertia ixx="1e-7" ixy="0" ixz="0" iyy="1e-7" iyz="0" izz="1e-7"/>
    </inertial>
  </link>
  <joint name="ee_fix_joint" type="fixed">
    <origin xyz="0 0 0.009" rpy="0 0 1.5707963267948966"/>
    <parent link="dynaarm_wrist_2"/>
    <child link="ee"/>
  </joint>

</robot>
