<?xml version="1.0"?>
<!--
  "PC-7 pedestal": a pedestal rock breaker boom beside a primary crusher (issue 14's test boom).
  Unlike the shipped DH-layout booms: plain URDF frames (every link frame parallel to the base
  at zero joint angles, the next joint's origin a pure translation), lift/tilt/breaker axes
  along -Y (positive angles raise), the slew bearing on a 1.0 m pedestal (the slew joint's
  origin), a pull-type breaker cylinder (extending it turns the breaker joint negative),
  a 3.5 t hammer and about 7 m reach. The hammer is vertical when lift + tilt + breaker = 0.
  Engineering estimates, not a maker's data sheet.
-->
<robot name="pc_pedestal" xmlns:breaker="https://github.com/breaker-boom/breaker/urdf/1">

  <link name="base"/>

  <!-- slew bearing on top of a 1.0 m pedestal -->
  <joint name="slew" type="revolute">
    <parent link="base"/>
    <child link="slew_housing"/>
    <origin xyz="0 0 1.0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.6" upper="2.6" velocity="0.4" effort="90000"/>
  </joint>

  <link name="slew_housing">
    <inertial>
      <origin xyz="0.1 0 0.5" rpy="0 0 0"/>
      <mass value="1200"/>
      <inertia ixx="420" iyy="420" izz="380" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0 -0.5" rpy="0 0 0"/>
      <geometry><cylinder radius="0.5" length="1.0"/></geometry>
    </visual>
    <visual>
      <origin xyz="0.15 0 0.6" rpy="0 0 0"/>
      <geometry><box size="0.8 0.6 1.2"/></geometry>
    </visual>
      <collision>
      <origin xyz="0 0 -0.5" rpy="0 0 0"/>
      <geometry><cylinder radius="0.5" length="1.0"/></geometry>
    </collision>
    <collision>
      <origin xyz="0.15 0 0.6" rpy="0 0 0"/>
      <geometry><box size="0.8 0.6 1.2"/></geometry>
    </collision>
</link>

  <joint name="lift" type="revolute">
    <parent link="slew_housing"/>
    <child link="boom"/>
    <origin xyz="0.35 0 1.2" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0.2" upper="1.5" velocity="0.14" effort="700000"/>
  </joint>

  <!-- boom: 3.8 m along x, COM at 1.7 m -->
  <link name="boom">
    <inertial>
      <origin xyz="1.7 0 0" rpy="0 0 0"/>
      <mass value="1500"/>
      <inertia ixx="45.3" iyy="1830.3" izz="1825.0" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="1.9 0 0" rpy="0 0 0"/>
      <geometry><box size="3.8 0.4 0.45"/></geometry>
    </visual>
      <collision>
      <origin xyz="1.9 0 0" rpy="0 0 0"/>
      <geometry><box size="3.8 0.4 0.45"/></geometry>
    </collision>
</link>

  <joint name="tilt" type="revolute">
    <parent link="boom"/>
    <child link="arm"/>
    <origin xyz="3.8 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-2.65" upper="-0.95" velocity="0.18" effort="350000"/>
  </joint>

  <!-- arm: 2.8 m along x, COM at 1.2 m -->
  <link name="arm">
    <inertial>
      <origin xyz="1.2 0 0" rpy="0 0 0"/>
      <mass value="850"/>
      <inertia ixx="17.4" iyy="564.0" izz="564.0" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="1.4 0 0" rpy="0 0 0"/>
      <geometry><box size="2.8 0.35 0.35"/></geometry>
    </visual>
      <collision>
      <origin xyz="1.4 0 0" rpy="0 0 0"/>
      <geometry><box size="2.8 0.35 0.35"/></geometry>
    </collision>
</link>

  <joint name="breaker" type="revolute">
    <parent link="arm"/>
    <child link="hammer"/>
    <origin xyz="2.8 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="0.3" upper="1.85" velocity="0.4" effort="150000"/>
  </joint>

  <!-- hammer + bracket + tool: 3.5 t hanging along -z, COM 1.0 m below the pivot -->
  <link name="hammer">
    <inertial>
      <origin xyz="0.15 0 -1.0" rpy="0 0 0"/>
      <mass value="3500"/>
      <inertia ixx="1785.0" iyy="1785.0" izz="210.0" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0.15 0 -1.0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.3" length="2.0"/></geometry>
    </visual>
    <visual>
      <origin xyz="0.2 0 -2.0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.08" length="0.3"/></geometry>
    </visual>
      <collision>
      <origin xyz="0.15 0 -1.0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.3" length="2.0"/></geometry>
    </collision>
    <collision>
      <origin xyz="0.2 0 -2.0" rpy="0 0 0"/>
      <geometry><cylinder radius="0.08" length="0.3"/></geometry>
    </collision>
</link>

  <joint name="tool" type="fixed">
    <parent link="hammer"/>
    <child link="tool_tip"/>
    <origin xyz="0.2 0 -2.1" rpy="0 0 0"/>
  </joint>
  <link name="tool_tip"/>

  <!-- ============ closed-chain metadata (ignored by URDF parsers) ============ -->
  <breaker:tool link="tool_tip" axis="0 0 -1"/>

  <breaker:actuator name="slew_motor" kind="motor" joint="slew">
    <breaker:motor displacement="2.5e-4" gear_ratio="120"/>
    <breaker:valve nominal_flow="2.5e-3" nominal_pressure_drop="3.5e6" overlap_extend="0.21"
                   overlap_retract="0.19" bandwidth="40" damping="0.8"/>
    <breaker:chambers dead_volume="5.0e-3" leakage="1e-13"/>
    <breaker:friction coulomb="30" static="45" stribeck_velocity="1.0" viscous="0.8"/>
    <!-- designed by `breaker tune` (tau = 2 / omega_h,min; K for the gain and phase margins) -->
    <breaker:position_control gain="0.885" tau="0.3014"/>
  </breaker:actuator>

  <!-- lift cylinder: a = 1.10, b = 1.90, 220/140 mm, push -->
  <breaker:actuator name="lift_cylinder" kind="cylinder" joint="lift">
    <breaker:eye end="base" link="slew_housing" xyz="0.748594 0 0.174757"/>
    <breaker:eye end="rod" link="boom" xyz="1.862126 0 -0.377472"/>
    <breaker:bore diameter="0.220"/>
    <breaker:rod diameter="0.140"/>
    <breaker:stroke min="1.808" max="2.868"/>
    <breaker:valve nominal_flow="2.5e-3" nominal_pressure_drop="3.5e6" overlap_extend="0.20"
                   overlap_retract="0.20" bandwidth="40" damping="0.8"/>
    <breaker:chambers dead_volume="1.6e-3" leakage="1e-13"/>
    <breaker:friction coulomb="7000" static="10500" stribeck_velocity="0.01" viscous="14000"/>
    <!-- designed by `breaker tune` (tau = 2 / omega_h,min; K for the gain and phase margins) -->
    <breaker:position_control gain="1.607" tau="0.3014"/>
  </breaker:actuator>

  <!-- tilt (arm) cylinder along the boom's top: a = 1.90, b = 0.60, 180/110 mm, push -->
  <breaker:actuator name="tilt_cylinder" kind="cylinder" joint="tilt">
    <breaker:eye end="base" link="boom" xyz="1.937874 0 0.377472"/>
    <breaker:eye end="rod" link="arm" xyz="0.571980 0 0.181214"/>
    <breaker:bore diameter="0.180"/>
    <breaker:rod diameter="0.110"/>
    <breaker:stroke min="1.645" max="2.466"/>
    <breaker:valve nominal_flow="2.5e-3" nominal_pressure_drop="3.5e6" overlap_extend="0.21"
                   overlap_retract="0.19" bandwidth="40" damping="0.8"/>
    <breaker:chambers dead_volume="1.4e-3" leakage="1e-13"/>
    <breaker:friction coulomb="5000" static="7500" stribeck_velocity="0.01" viscous="12000"/>
    <!-- designed by `breaker tune` (tau = 2 / omega_h,min; K for the gain and phase margins) -->
    <breaker:position_control gain="1.593" tau="0.3014"/>
  </breaker:actuator>

  <!-- breaker (hammer) cylinder, pull type: extending it turns the hammer negative;
       a = 1.50, b = 0.45, 150/95 mm -->
  <breaker:actuator name="breaker_cylinder" kind="cylinder" joint="breaker">
    <breaker:eye end="base" link="arm" xyz="1.316843 0 0.224157"/>
    <breaker:eye end="rod" link="hammer" xyz="0.441766 0 0.085690"/>
    <breaker:bore diameter="0.150"/>
    <breaker:rod diameter="0.095"/>
    <breaker:stroke min="1.281" max="1.890"/>
    <breaker:valve nominal_flow="2.5e-3" nominal_pressure_drop="3.5e6" overlap_extend="0.20"
                   overlap_retract="0.20" bandwidth="40" damping="0.8"/>
    <breaker:chambers dead_volume="1.2e-3" leakage="1e-13"/>
    <breaker:friction coulomb="3000" static="4500" stribeck_velocity="0.01" viscous="12000"/>
    <!-- designed by `breaker tune` (tau = 2 / omega_h,min; K for the gain and phase margins) -->
    <breaker:position_control gain="1.669" tau="0.3014"/>
  </breaker:actuator>

  <!-- CAN message layout of this boom (file beside this URDF) -->
  <breaker:can dbc="pc_pedestal.dbc"/>

  <!-- hydraulic circuit: 240 bar supply, 260 bar relief, 2 bar tank, 180 l/min pump, 1.0 GPa -->
  <breaker:hydraulics supply_pressure="24.0e6" tank_pressure="2.0e5" relief_pressure="26.0e6"
                      pump_flow="3.0e-3" bulk_modulus="1.0e9"/>
  <breaker:hammer blow_frequency="6" percussive_force="12000" min_feed_force="30000"/>
</robot>
