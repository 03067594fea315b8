<?xml version="1.0"?>
<!--
  A five-joint boom ("RS side-tilt"): slew, lift, tilt, breaker tilt, and a hammer side-tilt
  (roll) joint between a bracket on the breaker joint and the hammer, about the bracket's x axis
  (horizontal in the boom plane when the hammer hangs vertical), driven by its own cylinder. The
  side-tilt lets the hammer lean sideways onto a rock face; in the sequence it holds the hammer
  vertical (task space x, y, z, pitch: one redundant joint, so no closed-form IK: the QP IK
  solves it). Lift and tilt geometry as mc_compact.urdf, a 1.25 t hammer on a 120 kg bracket.
  Metadata format in README.md.
-->
<robot name="rs_sidetilt" xmlns:breaker="https://github.com/breaker-boom/breaker/urdf/1">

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
    <limit lower="0.489" upper="1.753" velocity="0.25" effort="200000"/>
  </joint>

  <!-- L2 = 2.10, r2 = 1.00 -->
  <link name="boom">
    <inertial>
      <origin xyz="1.0 0 0" rpy="0 0 0"/>
      <mass value="420"/>
      <inertia ixx="12" iyy="154.35" izz="154.35" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="1.05 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><box size="0.25 0.22 2.1"/></geometry>
    </visual>
    <collision>
      <origin xyz="1.05 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><box size="0.25 0.22 2.1"/></geometry>
    </collision>
  </link>

  <joint name="tilt" type="revolute">
    <parent link="boom"/>
    <child link="arm"/>
    <origin xyz="2.1 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-2.085" upper="-0.611" velocity="0.35" effort="100000"/>
  </joint>

  <!-- L3 = 1.70, r3 = 0.70 -->
  <link name="arm">
    <inertial>
      <origin xyz="0.7 0 0" rpy="0 0 0"/>
      <mass value="260"/>
      <inertia ixx="6" iyy="62.62" izz="62.62" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0.85 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><box size="0.22 0.2 1.7"/></geometry>
    </visual>
    <collision>
      <origin xyz="0.85 0 0" rpy="0 1.5707963267948966 0"/>
      <geometry><box size="0.22 0.2 1.7"/></geometry>
    </collision>
  </link>

  <joint name="breaker" type="revolute">
    <parent link="arm"/>
    <child link="bracket"/>
    <origin xyz="1.7 0 0" rpy="0 0 0"/>
    <axis xyz="0 0 1"/>
    <limit lower="-3.416" upper="-1.607" velocity="0.45" effort="50000"/>
  </joint>

  <!-- the side-tilt bracket: carries the breaker cylinder's rod eye and the roll pivot -->
  <link name="bracket">
    <inertial>
      <origin xyz="0.1 0.15 0" rpy="0 0 0"/>
      <mass value="120"/>
      <inertia ixx="4" iyy="3" izz="4" ixy="0" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0.1 0.15 0" rpy="0 0 0"/>
      <geometry><box size="0.3 0.35 0.5"/></geometry>
    </visual>
    <collision>
      <origin xyz="0.1 0.15 0" rpy="0 0 0"/>
      <geometry><box size="0.3 0.35 0.5"/></geometry>
    </collision>
  </link>

  <!-- side-tilt: about the bracket's x axis through the tool line, 0.35 m below the breaker pivot -->
  <joint name="roll" type="revolute">
    <parent link="bracket"/>
    <child link="hammer"/>
    <origin xyz="0.2 0.35 0" rpy="0 0 0"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.30" upper="0.30" velocity="0.3" effort="30000"/>
  </joint>

  <!-- tool line along y of the hammer frame; COM 0.25 m off the tool line -->
  <link name="hammer">
    <inertial>
      <origin xyz="0.25 0.15 0" rpy="0 0 0"/>
      <mass value="1250"/>
      <inertia ixx="430" iyy="68" izz="430" ixy="17" ixz="0" iyz="0"/>
    </inertial>
    <visual>
      <origin xyz="0 0.35 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.19" length="1.4"/></geometry>
    </visual>
    <visual>
      <origin xyz="0 1.225 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.05" length="0.35"/></geometry>
    </visual>
    <collision>
      <origin xyz="0 0.35 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.19" length="1.4"/></geometry>
    </collision>
    <collision>
      <origin xyz="0 1.225 0" rpy="1.5707963267948966 0 0"/>
      <geometry><cylinder radius="0.05" length="0.35"/></geometry>
    </collision>
  </link>

  <joint name="tool" type="fixed">
    <parent link="hammer"/>
    <child link="tool_tip"/>
    <origin xyz="0 1.4 0" rpy="-1.5707963267948966 0 1.5707963267948966"/>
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
    <breaker:position_control gain="1.334" tau="0.2138"/>
  </breaker:actuator>

  <breaker:actuator name="lift_cylinder" kind="cylinder" joint="lift">
    <breaker:eye end="base" link="turret" xyz="0.200534 -0.06 0.584533"/>
    <breaker:eye end="rod" link="boom" xyz="1.19046 -0.151 0.06"/>
    <breaker:bore diameter="0.140"/>
    <breaker:rod diameter="0.090"/>
    <breaker:stroke min="1.00" max="1.60"/>
    <!-- hydraulics of this actuator (README.md, "Hydraulics"); friction in N, m/s -->
    <breaker:valve nominal_flow="1.0e-3" nominal_pressure_drop="3.5e6" overlap_extend="0.18"
                   overlap_retract="0.22" bandwidth="45" damping="0.75"/>
    <breaker:chambers dead_volume="0.8e-3" leakage="1e-13"/>
    <breaker:friction coulomb="3000" static="4500" stribeck_velocity="0.01" viscous="6000"/>
    <!-- designed by `breaker tune` (tau = 2 / omega_h,min; K for the gain and phase margins) -->
    <breaker:position_control gain="2.156" tau="0.2138"/>
  </breaker:actuator>

  <breaker:actuator name="tilt_cylinder" kind="cylinder" joint="tilt">
    <breaker:eye end="base" link="boom" xyz="0.877315 0.25989 0"/>
    <breaker:eye end="rod" link="arm" xyz="-0.430464 0.13115 0"/>
    <breaker:bore diameter="0.110"/>
    <breaker:rod diameter="0.070"/>
    <breaker:stroke min="0.95" max="1.55"/>
    <!-- hydraulics of this actuator (README.md, "Hydraulics"); friction in N, m/s -->
    <breaker:valve nominal_flow="1.0e-3" nominal_pressure_drop="3.5e6" overlap_extend="0.19"
                   overlap_retract="0.19" bandwidth="45" damping="0.75"/>
    <breaker:chambers dead_volume="0.8e-3" leakage="1e-13"/>
    <breaker:friction coulomb="2000" static="3000" stribeck_velocity="0.01" viscous="6000"/>
    <!-- designed by `breaker tune` (tau = 2 / omega_h,min; K for the gain and phase margins) -->
    <breaker:position_control gain="2.236" tau="0.2138"/>
  </breaker:actuator>

  <breaker:actuator name="breaker_cylinder" kind="cylinder" joint="breaker">
    <breaker:eye end="base" link="arm" xyz="0.808759 0.125256 0"/>
    <breaker:eye end="rod" link="bracket" xyz="-0.273117 -0.166754 0"/>
    <breaker:bore diameter="0.100"/>
    <breaker:rod diameter="0.060"/>
    <breaker:stroke min="0.75" max="1.20"/>
    <!-- hydraulics of this actuator (README.md, "Hydraulics"); friction in N, m/s -->
    <breaker:valve nominal_flow="1.0e-3" nominal_pressure_drop="3.5e6" overlap_extend="0.20"
                   overlap_retract="0.18" bandwidth="45" damping="0.75"/>
    <breaker:chambers dead_volume="0.7e-3" leakage="1e-13"/>
    <breaker:friction coulomb="1200" static="1800" stribeck_velocity="0.01" viscous="6000"/>
    <!-- designed by `breaker tune` (tau = 2 / omega_h,min; K for the gain and phase margins) -->
    <breaker:position_control gain="2.18" tau="0.2138"/>
  </breaker:actuator>

  <breaker:actuator name="roll_cylinder" kind="cylinder" joint="roll">
    <!-- base eye on the bracket, rod eye on the hammer, 0.245 m moment arm about the roll axis -->
    <breaker:eye end="base" link="bracket" xyz="0.2 0.10 0.30"/>
    <breaker:eye end="rod" link="hammer" xyz="0 0.35 0.18"/>
    <breaker:bore diameter="0.080"/>
    <breaker:rod diameter="0.045"/>
    <breaker:stroke min="0.50" max="0.74"/>
    <!-- hydraulics of this actuator (README.md, "Hydraulics"); friction in N, m/s -->
    <breaker:valve nominal_flow="0.6e-3" nominal_pressure_drop="3.5e6" overlap_extend="0.20"
                   overlap_retract="0.20" bandwidth="45" damping="0.75"/>
    <breaker:chambers dead_volume="0.4e-3" leakage="1e-13"/>
    <breaker:friction coulomb="800" static="1200" stribeck_velocity="0.01" viscous="4000"/>
    <breaker:position_control gain="2.216" tau="0.2138"/>
  </breaker:actuator>

  <!-- CAN message layout of this boom's sensors and valves (file beside this URDF) -->
  <breaker:can dbc="rs_sidetilt.dbc"/>

  <!-- hydraulic circuit (see README.md, "Hydraulics"): 200 bar supply, 220 bar relief, 2 bar tank,
       80 l/min pump shared by all sections, effective bulk modulus 1.0 GPa -->
  <breaker:hydraulics supply_pressure="20.0e6" tank_pressure="2.0e5" relief_pressure="22.0e6"
                      pump_flow="1.3333e-3" bulk_modulus="1.0e9"/>
  <!-- hydraulic hammer: blows per second, percussive reaction amplitude (N), feed force that breaks rock (N) -->
  <breaker:hammer blow_frequency="10" percussive_force="4000" min_feed_force="10000"/>
</robot>
