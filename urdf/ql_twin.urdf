<?xml version="1.0"?>
<!--
  A quarry boom with twin lift cylinders and an H-link on the hammer cylinder ("QL twin"):
  the mobile-crusher layout of mc_compact.urdf stretched (boom 2.5 m, arm 1.9 m, hammer 1.9 m,
  1.6 t hammer), lifted by two cylinders 0.28 m either side of the boom plane, each on its own
  valve section, and a hammer cylinder that turns the hammer through a rocker (0.432 m) and a
  coupler (0.224 m): the four-bar gives the hammer its 104 deg of travel from a 0.47 m stroke.
  Same frame convention as x88_540r.urdf (thesis Table 2.1 structure); metadata in README.md.
-->
<robot name="ql_twin" xmlns:breaker="https://github.com/breaker-boom/breaker/urdf/1">

  <link name="base"/>

  <joint name="slew" type="revolute">
    <parent link="base"/>
    <child link="turret"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.618" upper="2.618" velocity="0.6" effort="25000"/>
  </joint>

  <link name="turret">
    <inertial>
      <origin xyz="0 0 0.15" rpy="0 0 0"/>
      <mass value="450"/>
      <inertia ixx="100" iyy="100" izz="120" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.45" rpy="0 0 0"/>
      <geometry><cylinder radius="0.35" length="0.9"/></geometry>
    </visual>
      <collision>
      <origin xyz="0 0 0.45" rpy="0 0 0"/>
      <geometry><cylinder radius="0.35" length="0.9"/></geometry>
    </collision>
</link>

  <!-- d1 = 0.90, a1 = -L1 = -0.25, alpha1 = +pi/2 -->
  <joint name="lift" type="revolute">
    <parent link="turret"/>
    <child link="boom"/>
    <origin xyz="-0.25 0 0.9" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.489" upper="1.753" velocity="0.25" effort="300000"/>
  </joint>

  <!-- L2 = 2.50, r2 = 1.20 -->
  <link name="boom">
    <inertial>
      <origin xyz="1.2 0 0" rpy="0 0 0"/>
      <mass value="520"/>
      <inertia ixx="15" iyy="270.8" izz="270.8" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="1.25 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><box size="0.26 0.24 2.5"/></geometry>
    </visual>
      <collision>
      <origin xyz="1.25 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><box size="0.26 0.24 2.5"/></geometry>
    </collision>
</link>

  <joint name="tilt" type="revolute">
    <parent link="boom"/>
    <child link="arm"/>
    <origin xyz="2.5 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.085" upper="-0.611" velocity="0.35" effort="150000"/>
  </joint>

  <!-- L3 = 1.90, r3 = 0.80 -->
  <link name="arm">
    <inertial>
      <origin xyz="0.8 0 0" rpy="0 0 0"/>
      <mass value="300"/>
      <inertia ixx="7" iyy="90.3" izz="90.3" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0.95 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><box size="0.22 0.2 1.9"/></geometry>
    </visual>
      <collision>
      <origin xyz="0.95 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><box size="0.22 0.2 1.9"/></geometry>
    </collision>
</link>

  <joint name="breaker" type="revolute">
    <parent link="arm"/>
    <child link="hammer"/>
    <origin xyz="1.9 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.416" upper="-1.607" velocity="0.45" effort="60000"/>
  </joint>

  <!-- L4 = 0.20, L6 = 1.90; COM off the link line (0.40 along x4, 0.60 along y4) -->
  <link name="hammer">
    <inertial>
      <origin xyz="0.4 0.6 0" rpy="0 0 0"/>
      <mass value="1600"/>
      <inertia ixx="620" iyy="90" izz="620" ixy="20" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0.2 0.8 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.2" length="1.5"/></geometry>
    </visual>
    <visual>
      <origin xyz="0.2 1.725 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.055" length="0.35"/></geometry>
    </visual>
      <collision>
      <origin xyz="0.2 0.8 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.2" length="1.5"/></geometry>
    </collision>
    <collision>
      <origin xyz="0.2 1.725 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.055" length="0.35"/></geometry>
    </collision>
</link>

  <joint name="tool" type="fixed">
    <parent link="hammer"/>
    <child link="tool_tip"/>
    <origin xyz="0.2 1.9 0" rpy="-1.5707963267948966 0 1.5707963267948966"/>
  </joint>
  <link name="tool_tip"/>

  <!-- ============ closed-chain metadata (ignored by URDF parsers) ============ -->
  <breaker:tool link="tool_tip" axis="1 0 0"/>

  <breaker:actuator name="slew_motor" kind="motor" joint="slew">
    <breaker:motor displacement="1.0e-4" gear_ratio="80"/>
    <!-- hydraulics of this actuator (README.md, "Hydraulics"); friction in N m and rad/s of the motor shaft -->
    <breaker:valve nominal_flow="1.0e-3" nominal_pressure_drop="3.5e6" overlap_extend="0.20"
                   overlap_retract="0.16" bandwidth="45" damping="0.75"/>
    <breaker:chambers dead_volume="2.0e-3" leakage="1e-13"/>
    <breaker:friction coulomb="10" static="15" stribeck_velocity="1.0" viscous="0.3"/>
    <!-- designed by `breaker tune` (tau = 2 / omega_h,min; K for the gain and phase margins) -->
    <breaker:position_control gain="0.964" tau="0.2733"/>
  </breaker:actuator>

  <!-- twin lift cylinders 0.28 m either side of the boom plane, each on its own valve section:
       the joint's torque is shared between them (J_c has two rows for the lift) -->
  <breaker:actuator name="lift_cylinder_left" kind="cylinder" joint="lift">
    <breaker:eye end="base" link="turret" xyz="0.200534 -0.28 0.584533"/>
    <breaker:eye end="rod" link="boom" xyz="1.19046 -0.151 0.28"/>
    <breaker:bore diameter="0.100"/>
    <breaker:rod diameter="0.063"/>
    <breaker:stroke min="1.00" max="1.60"/>
    <!-- hydraulics of this actuator (README.md, "Hydraulics"); friction in N, m/s -->
    <breaker:valve nominal_flow="0.8e-3" nominal_pressure_drop="3.5e6" overlap_extend="0.18"
                   overlap_retract="0.22" bandwidth="45" damping="0.75"/>
    <breaker:chambers dead_volume="0.6e-3" leakage="1e-13"/>
    <breaker:friction coulomb="2000" static="3000" stribeck_velocity="0.01" viscous="4000"/>
    <!-- designed by `breaker tune` (tau = 2 / omega_h,min; K for the gain and phase margins) -->
    <breaker:position_control gain="1.828" tau="0.2733"/>
  </breaker:actuator>

  <breaker:actuator name="lift_cylinder_right" kind="cylinder" joint="lift">
    <breaker:eye end="base" link="turret" xyz="0.200534 0.28 0.584533"/>
    <breaker:eye end="rod" link="boom" xyz="1.19046 -0.151 -0.28"/>
    <breaker:bore diameter="0.100"/>
    <breaker:rod diameter="0.063"/>
    <breaker:stroke min="1.00" max="1.60"/>
    <breaker:valve nominal_flow="0.8e-3" nominal_pressure_drop="3.5e6" overlap_extend="0.18"
                   overlap_retract="0.22" bandwidth="45" damping="0.75"/>
    <breaker:chambers dead_volume="0.6e-3" leakage="1e-13"/>
    <breaker:friction coulomb="2000" static="3000" stribeck_velocity="0.01" viscous="4000"/>
    <!-- designed by `breaker tune` (tau = 2 / omega_h,min; K for the gain and phase margins) -->
    <breaker:position_control gain="1.828" tau="0.2733"/>
  </breaker:actuator>

  <breaker:actuator name="tilt_cylinder" kind="cylinder" joint="tilt">
    <breaker:eye end="base" link="boom" xyz="1.277315 0.25989 0"/>
    <breaker:eye end="rod" link="arm" xyz="-0.430464 0.13115 0"/>
    <breaker:bore diameter="0.125"/>
    <breaker:rod diameter="0.080"/>
    <breaker:stroke min="0.95" max="1.55"/>
    <!-- hydraulics of this actuator (README.md, "Hydraulics"); friction in N, m/s -->
    <breaker:valve nominal_flow="1.0e-3" nominal_pressure_drop="3.5e6" overlap_extend="0.19"
                   overlap_retract="0.19" bandwidth="45" damping="0.75"/>
    <breaker:chambers dead_volume="0.8e-3" leakage="1e-13"/>
    <breaker:friction coulomb="2500" static="3700" stribeck_velocity="0.01" viscous="6000"/>
    <!-- designed by `breaker tune` (tau = 2 / omega_h,min; K for the gain and phase margins) -->
    <breaker:position_control gain="1.857" tau="0.2733"/>
  </breaker:actuator>

  <!-- the hammer cylinder pushes the pin joining a rocker (pivot on the arm) and a coupler
       (pin on the hammer): an H-link four-bar, closed by the model (README.md, "Linkage") -->
  <breaker:actuator name="breaker_cylinder" kind="cylinder" joint="breaker">
    <breaker:eye end="base" link="arm" xyz="0.65 0.17 0"/>
    <breaker:linkage rocker_pivot="1.790 0.189 0" rocker_length="0.432"
                     coupler_pin="0.183 0.198 0" coupler_length="0.224" branch="-1"/>
    <breaker:bore diameter="0.110"/>
    <breaker:rod diameter="0.063"/>
    <breaker:stroke min="0.82" max="1.31"/>
    <!-- hydraulics of this actuator (README.md, "Hydraulics"); friction in N, m/s -->
    <breaker:valve nominal_flow="1.0e-3" nominal_pressure_drop="3.5e6" overlap_extend="0.20"
                   overlap_retract="0.18" bandwidth="45" damping="0.75"/>
    <breaker:chambers dead_volume="0.7e-3" leakage="1e-13"/>
    <breaker:friction coulomb="1500" static="2200" stribeck_velocity="0.01" viscous="6000"/>
    <!-- designed by `breaker tune` (tau = 2 / omega_h,min; K for the gain and phase margins) -->
    <breaker:position_control gain="1.837" tau="0.2733"/>
  </breaker:actuator>

  <!-- CAN message layout of this boom's sensors and valves (file beside this URDF) -->
  <breaker:can dbc="ql_twin.dbc"/>

  <!-- hydraulic circuit (see README.md, "Hydraulics"): 210 bar supply, 230 bar relief, 2 bar tank,
       120 l/min pump shared by all five sections, effective bulk modulus 1.0 GPa -->
  <breaker:hydraulics supply_pressure="21.0e6" tank_pressure="2.0e5" relief_pressure="23.0e6"
                      pump_flow="2.0e-3" bulk_modulus="1.0e9"/>
  <!-- hydraulic hammer: blows per second, percussive reaction amplitude (N), feed force that breaks rock (N) -->
  <breaker:hammer blow_frequency="9" percussive_force="6000" min_feed_force="14000"/>
</robot>
