<?xml version="1.0"?>
<!--
  Reference pedestal rock breaker boom of the class studied by Hulttinen (2017), "X88-540R".
  Numbers: ../shared/reference-boom.md (engineering estimates). Frames follow thesis Table 2.1
  (standard DH): each link frame is the DH frame of its joint *before* the constant part
  Tz(d) Tx(a) Rx(alpha), which sits in the next joint's <origin>. The tool axis is the +x axis
  of the tool_tip frame; the hammer is vertical when theta2 + theta3 + theta4 = -pi.
  The breaker:* elements are the closed-chain (cylinder) metadata, documented in README.md.
-->
<robot name="x88_540r" xmlns:breaker="https://github.com/breaker-boom/breaker/urdf/1">

  <link name="base"/>

  <joint name="slew" type="revolute">
    <parent link="base"/>
    <child link="slew_housing"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.356" upper="2.356" velocity="0.5" effort="53500"/>
  </joint>

  <link name="slew_housing">
    <inertial>
      <origin xyz="0 0 0.2" rpy="0 0 0"/>
      <mass value="800"/>
      <inertia ixx="250" iyy="250" izz="300" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0 0.6" rpy="0 0 0"/>
      <geometry><cylinder radius="0.45" length="1.2"/></geometry>
    </visual>
      <collision>
      <origin xyz="0 0 0.6" rpy="0 0 0"/>
      <geometry><cylinder radius="0.45" length="1.2"/></geometry>
    </collision>
</link>

  <!-- DH row 1: d1 = 1.20, a1 = -L1 = -0.40, alpha1 = +pi/2 -->
  <joint name="lift" type="revolute">
    <parent link="slew_housing"/>
    <child link="boom"/>
    <origin xyz="-0.4 0 1.2" rpy="1.5707963267948966 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="0.455" upper="1.757" velocity="0.2" effort="400000"/>
  </joint>

  <!-- boom: L2 = 2.80 along x, COM r2 = 1.30, I = m L2^2 / 12 about z -->
  <link name="boom">
    <inertial>
      <origin xyz="1.3 0 0" rpy="0 0 0"/>
      <mass value="900"/>
      <inertia ixx="30" iyy="588" izz="588" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="1.4 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><box size="0.35 0.3 2.8"/></geometry>
    </visual>
      <collision>
      <origin xyz="1.4 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><box size="0.35 0.3 2.8"/></geometry>
    </collision>
</link>

  <joint name="tilt" type="revolute">
    <parent link="boom"/>
    <child link="arm"/>
    <origin xyz="2.8 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.342" upper="-0.647" velocity="0.3" effort="200000"/>
  </joint>

  <!-- arm: L3 = 2.20 along x, COM r3 = 0.90, I = m L3^2 / 12 about z -->
  <link name="arm">
    <inertial>
      <origin xyz="0.9 0 0" rpy="0 0 0"/>
      <mass value="550"/>
      <inertia ixx="15" iyy="221.8333" izz="221.8333" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="1.1 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><box size="0.3 0.25 2.2"/></geometry>
    </visual>
      <collision>
      <origin xyz="1.1 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><box size="0.3 0.25 2.2"/></geometry>
    </collision>
</link>

  <joint name="breaker" type="revolute">
    <parent link="arm"/>
    <child link="hammer"/>
    <origin xyz="2.2 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.46" upper="-1.659" velocity="0.4" effort="100000"/>
  </joint>

  <!-- hammer + bracket + tool: L4 = 0.30 along x4, COM r4 = 0.90 on x4 (sheet), tool along y4 -->
  <link name="hammer">
    <inertial>
      <origin xyz="0.9 0 0" rpy="0 0 0"/>
      <mass value="2500"/>
      <inertia ixx="1200" iyy="150" izz="1200" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0.3 0.95 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.25" length="1.9"/></geometry>
    </visual>
    <visual>
      <origin xyz="0.3 2.175 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.07" length="0.55"/></geometry>
    </visual>
      <collision>
      <origin xyz="0.3 0.95 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.25" length="1.9"/></geometry>
    </collision>
    <collision>
      <origin xyz="0.3 2.175 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.07" length="0.55"/></geometry>
    </collision>
</link>

  <!-- DH row 5: a5 = L6 = 2.45, alpha5 = -pi/2, theta5 = pi/2 (fixed) after a4 = L4 = 0.30 -->
  <joint name="tool" type="fixed">
    <parent link="hammer"/>
    <child link="tool_tip"/>
    <origin xyz="0.3 2.45 0" rpy="-1.5707963267948966 0 1.5707963267948966"/>
  </joint>
  <link name="tool_tip"/>

  <!-- ============ closed-chain metadata (ignored by URDF parsers) ============ -->
  <breaker:tool link="tool_tip" axis="1 0 0"/>

  <breaker:actuator name="slew_motor" kind="motor" joint="slew">
    <breaker:motor displacement="1.6e-4" gear_ratio="100"/>
    <!-- hydraulics of this actuator (README.md, "Hydraulics"); friction in N m and rad/s of the motor shaft -->
    <breaker:valve nominal_flow="1.6667e-3" nominal_pressure_drop="3.5e6" overlap_extend="0.22"
                   overlap_retract="0.18" bandwidth="40" damping="0.8"/>
    <breaker:chambers dead_volume="4.5e-3" leakage="1e-13"/>
    <breaker:friction coulomb="20" static="30" stribeck_velocity="1.0" viscous="0.5"/>
    <!-- designed by `breaker tune` (tau = 2 / omega_h,min; K for the gain and phase margins) -->
    <breaker:position_control gain="1.184" tau="0.242"/>
  </breaker:actuator>

  <!-- lift cylinder: a = 0.70, b = 1.60, 180/110 mm, 1.30 .. 2.10 m eye to eye -->
  <breaker:actuator name="lift_cylinder" kind="cylinder" joint="lift">
    <breaker:eye end="base" link="slew_housing" xyz="0.136231 0 0.750049"/>
    <breaker:eye end="rod" link="boom" xyz="1.55655 -0.37034 0"/>
    <breaker:bore diameter="0.180"/>
    <breaker:rod diameter="0.110"/>
    <breaker:stroke min="1.30" max="2.10"/>
    <!-- hydraulics of this actuator (README.md, "Hydraulics"); friction in N, m/s -->
    <breaker:valve nominal_flow="1.6667e-3" nominal_pressure_drop="3.5e6" overlap_extend="0.20"
                   overlap_retract="0.20" bandwidth="40" damping="0.8"/>
    <breaker:chambers dead_volume="1.2e-3" leakage="1e-13"/>
    <breaker:friction coulomb="5000" static="7500" stribeck_velocity="0.01" viscous="10000"/>
    <!-- designed by `breaker tune` (tau = 2 / omega_h,min; K for the gain and phase margins) -->
    <breaker:position_control gain="1.923" tau="0.242"/>
  </breaker:actuator>

  <!-- tilt (arm) cylinder: a = 1.60, b = 0.55, 140/90 mm, 1.25 .. 2.05 m -->
  <breaker:actuator name="tilt_cylinder" kind="cylinder" joint="tilt">
    <breaker:eye end="base" link="boom" xyz="1.22431 0.277837 0"/>
    <breaker:eye end="rod" link="arm" xyz="-0.530292 0.145913 0"/>
    <breaker:bore diameter="0.140"/>
    <breaker:rod diameter="0.090"/>
    <breaker:stroke min="1.25" max="2.05"/>
    <!-- hydraulics of this actuator (README.md, "Hydraulics"); friction in N, m/s -->
    <breaker:valve nominal_flow="1.6667e-3" nominal_pressure_drop="3.5e6" overlap_extend="0.21"
                   overlap_retract="0.19" bandwidth="40" damping="0.8"/>
    <breaker:chambers dead_volume="1.2e-3" leakage="1e-13"/>
    <breaker:friction coulomb="3500" static="5250" stribeck_velocity="0.01" viscous="10000"/>
    <!-- designed by `breaker tune` (tau = 2 / omega_h,min; K for the gain and phase margins) -->
    <breaker:position_control gain="1.942" tau="0.242"/>
  </breaker:actuator>

  <!-- breaker (hammer) cylinder: a = 1.20, b = 0.40, 125/80 mm, 0.95 .. 1.55 m -->
  <breaker:actuator name="breaker_cylinder" kind="cylinder" joint="breaker">
    <breaker:eye end="base" link="arm" xyz="1.00457 0.104587 0"/>
    <breaker:eye end="rod" link="hammer" xyz="-0.27484 -0.290625 0"/>
    <breaker:bore diameter="0.125"/>
    <breaker:rod diameter="0.080"/>
    <breaker:stroke min="0.95" max="1.55"/>
    <!-- hydraulics of this actuator (README.md, "Hydraulics"); friction in N, m/s -->
    <breaker:valve nominal_flow="1.6667e-3" nominal_pressure_drop="3.5e6" overlap_extend="0.20"
                   overlap_retract="0.20" bandwidth="40" damping="0.8"/>
    <breaker:chambers dead_volume="1.0e-3" leakage="1e-13"/>
    <breaker:friction coulomb="2000" static="3000" stribeck_velocity="0.01" viscous="10000"/>
    <!-- designed by `breaker tune` (tau = 2 / omega_h,min; K for the gain and phase margins) -->
    <breaker:position_control gain="1.937" tau="0.242"/>
  </breaker:actuator>

  <!-- CAN message layout of this boom's sensors and valves (file beside this URDF) -->
  <breaker:can dbc="breaker_canopen.dbc"/>

  <!-- hydraulic circuit (see README.md, "Hydraulics"): 210 bar supply, 230 bar relief, 2 bar tank,
       120 l/min pump shared by all sections, effective bulk modulus 1.0 GPa -->
  <breaker:hydraulics supply_pressure="21.0e6" tank_pressure="2.0e5" relief_pressure="23.0e6"
                      pump_flow="2.0e-3" bulk_modulus="1.0e9"/>
  <!-- hydraulic hammer: blows per second, percussive reaction amplitude (N), feed force that breaks rock (N) -->
  <breaker:hammer blow_frequency="8" percussive_force="8000" min_feed_force="20000"/>
</robot>
