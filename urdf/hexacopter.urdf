<?xml version="1.0"?>
<!--
  A Firefly-like hexacopter for the active_mvs simulator (figures from
  /work/shared/notes/hexacopter.md, the published RotorS firefly values; our own file).

  What the simulator reads (src/sim/vehicle_model.cpp, docs/simulator.md):
  - Every link's <inertial>: the rigid body's mass is their sum and its inertia their sum
    about base_link (parallel-axis terms included). The mass centre must lie within 1 cm of
    the base_link origin.
  - Rotors: every `continuous` joint whose parent is base_link, in joint-name order. The
    joint origin is the rotor centre; the axis sign is the spin direction (0 0 1: counter-
    clockwise seen from above, 0 0 -1: clockwise); <limit velocity> is the maximum rotor
    speed in rad/s.
  - Cameras: the links `camera_left_optical` and `camera_right_optical` (optical convention,
    z forward, x right, y down), found by chaining the joints from base_link.
  - The collision shape: base_link's <collision> (cylinder, box or sphere, at the origin).
  - <active_mvs_multirotor>: the rotor aerodynamics that URDF has no element for
    (urdfdom ignores it; the loader reads it with tinyxml2):
      thrust_coefficient       k_f in F = k_f w^2 [N s^2]
      moment_coefficient       k_m in M = k_m F [m] (reaction torque, against the spin)
      motor_time_constant      first-order lag of the rotor speed [s]
      linear_drag_coefficient  body drag F = -c v [N s/m]
      angular_drag_coefficient body drag torque = -c omega [N m s]
-->
<robot name="hexacopter">
  <active_mvs_multirotor thrust_coefficient="8.54858e-06" moment_coefficient="0.016"
                         motor_time_constant="0.025" linear_drag_coefficient="0.25"
                         angular_drag_coefficient="0.002"/>

  <link name="base_link">
    <inertial>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <mass value="1.5"/>
      <inertia ixx="0.0347563" ixy="0" ixz="0" iyy="0.0458929" iyz="0" izz="0.0977"/>
    </inertial>
    <collision>
      <origin xyz="0 0 0" rpy="0 0 0"/>
      <!-- rotor tips: arm 0.215 m + propeller radius 0.1 m -->
      <geometry><cylinder radius="0.32" length="0.16"/></geometry>
    </collision>
  </link>

  <!-- Six rotors at 30, 90, ..., 330 degrees, arm 0.215 m, 0.037 m above the body. -->
  <link name="rotor_0"><inertial><mass value="0.005"/><inertia ixx="9.75e-07" ixy="0" ixz="0" iyy="4.17e-05" iyz="0" izz="4.26e-05"/></inertial></link>
  <link name="rotor_1"><inertial><mass value="0.005"/><inertia ixx="9.75e-07" ixy="0" ixz="0" iyy="4.17e-05" iyz="0" izz="4.26e-05"/></inertial></link>
  <link name="rotor_2"><inertial><mass value="0.005"/><inertia ixx="9.75e-07" ixy="0" ixz="0" iyy="4.17e-05" iyz="0" izz="4.26e-05"/></inertial></link>
  <link name="rotor_3"><inertial><mass value="0.005"/><inertia ixx="9.75e-07" ixy="0" ixz="0" iyy="4.17e-05" iyz="0" izz="4.26e-05"/></inertial></link>
  <link name="rotor_4"><inertial><mass value="0.005"/><inertia ixx="9.75e-07" ixy="0" ixz="0" iyy="4.17e-05" iyz="0" izz="4.26e-05"/></inertial></link>
  <link name="rotor_5"><inertial><mass value="0.005"/><inertia ixx="9.75e-07" ixy="0" ixz="0" iyy="4.17e-05" iyz="0" izz="4.26e-05"/></inertial></link>

  <!-- front-left, counter-clockwise -->
  <joint name="rotor_0_joint" type="continuous">
    <parent link="base_link"/><child link="rotor_0"/>
    <origin xyz="0.186195 0.1075 0.037" rpy="0 0 0"/>
    <axis xyz="0 0 1"/><limit effort="10" velocity="838"/>
  </joint>
  <!-- left, clockwise -->
  <joint name="rotor_1_joint" type="continuous">
    <parent link="base_link"/><child link="rotor_1"/>
    <origin xyz="0 0.215 0.037" rpy="0 0 0"/>
    <axis xyz="0 0 -1"/><limit effort="10" velocity="838"/>
  </joint>
  <!-- back-left, counter-clockwise -->
  <joint name="rotor_2_joint" type="continuous">
    <parent link="base_link"/><child link="rotor_2"/>
    <origin xyz="-0.186195 0.1075 0.037" rpy="0 0 0"/>
    <axis xyz="0 0 1"/><limit effort="10" velocity="838"/>
  </joint>
  <!-- back-right, clockwise -->
  <joint name="rotor_3_joint" type="continuous">
    <parent link="base_link"/><child link="rotor_3"/>
    <origin xyz="-0.186195 -0.1075 0.037" rpy="0 0 0"/>
    <axis xyz="0 0 -1"/><limit effort="10" velocity="838"/>
  </joint>
  <!-- right, counter-clockwise -->
  <joint name="rotor_4_joint" type="continuous">
    <parent link="base_link"/><child link="rotor_4"/>
    <origin xyz="0 -0.215 0.037" rpy="0 0 0"/>
    <axis xyz="0 0 1"/><limit effort="10" velocity="838"/>
  </joint>
  <!-- front-right, clockwise -->
  <joint name="rotor_5_joint" type="continuous">
    <parent link="base_link"/><child link="rotor_5"/>
    <origin xyz="0.186195 -0.1075 0.037" rpy="0 0 0"/>
    <axis xyz="0 0 -1"/><limit effort="10" velocity="838"/>
  </joint>

  <!-- Stereo camera: mount at the front, pitched 5 degrees down (positive pitch about y
       turns x towards -z); left and right cameras 0.11 m apart; optical frames. -->
  <link name="camera_link"/>
  <joint name="camera_joint" type="fixed">
    <parent link="base_link"/><child link="camera_link"/>
    <origin xyz="0.13 0 -0.03" rpy="0 0.0872664626 0"/>
  </joint>
  <link name="camera_left_link"/>
  <joint name="camera_left_joint" type="fixed">
    <parent link="camera_link"/><child link="camera_left_link"/>
    <origin xyz="0 0.055 0" rpy="0 0 0"/>
  </joint>
  <link name="camera_right_link"/>
  <joint name="camera_right_joint" type="fixed">
    <parent link="camera_link"/><child link="camera_right_link"/>
    <origin xyz="0 -0.055 0" rpy="0 0 0"/>
  </joint>
  <link name="camera_left_optical"/>
  <joint name="camera_left_optical_joint" type="fixed">
    <parent link="camera_left_link"/><child link="camera_left_optical"/>
    <origin xyz="0 0 0" rpy="-1.5707963268 0 -1.5707963268"/>
  </joint>
  <link name="camera_right_optical"/>
  <joint name="camera_right_optical_joint" type="fixed">
    <parent link="camera_right_link"/><child link="camera_right_optical"/>
    <origin xyz="0 0 0" rpy="-1.5707963268 0 -1.5707963268"/>
  </joint>
</robot>
