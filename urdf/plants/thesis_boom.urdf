<?xml version="1.0"?>
<!--
  PLANT, not a controller model: a reconstruction of the boom Hulttinen (2017) measured (sec. 4.2,
  Figs. 4.4-4.11), for `breaker thesis-experiment`. It is x88_540r.urdf (the controller's nominal
  model, unchanged geometry, masses and cylinders) plus the physics the real boom showed and the
  nominal model lacks, each value argued in a comment beside it. The controller is never given
  this file; campaigns judge controllers on it.

  What was fitted, and on what (review B1): the thesis gives three numbers for its protocol
  (Table 4.1 gains unscaled, no pressure feedback): a maximum Cartesian error "up to 17 cm", a
  static error on Y of "about 3 cm" read from Fig. 4.7 (target 35), and approach overshoots "up
  to 10 cm" on Z. Three values here are fitted, on target 35 alone, one figure each:
    slew overlap_extend 0.224 (-> static Y at 35, P),  slew flow_gain_extend 0.9 (-> max error at
    35, P), lift flow_gain_retract 1.9 and tilt flow_gain_extend 1.4 (-> overshoot at 35 with
    feedforward; with P the protocol gives ~10.7 cm on the nominal model already).
  The hoses are fitted to the thesis' measured 0.7 s period (sec. 4.2) at target 31. Everything
  else is set from the thesis' words or hydraulics references (comments beside each value).
  Held out, i.e. validation (tests/test_thesis_experiment.py, `breaker thesis-experiment`):
  targets 11, 31, 15 and 23 (each at most 17 cm / 3 cm / 10 cm, within 30 %), the lag on positive
  slew openings, the slew valve oscillating around zero during the moves at Table 4.1 gains, no
  hunting at rest, and feedforward no better than P. Misses (2026-12-15): target 11's maximum
  error (P 0.237 m, +39 %), and feedforward no better than P holds at 15 and 23 only (at 35 it
  is 8 % better); see urdf/README.md, "Plants".

  Original header of x88_540r.urdf:
  Reference pedestal rock breaker boom of the class studied by Hulttinen (2017), "X88-540R".
  Numbers: ../shared/reference-boom.md (engineering estimates). Frames follow thesis Table 2.1
  (standard DH): each link frame is the DH frame of its joint *before* the constant part
  Tz(d) Tx(a) Rx(alpha), which sits in the next joint's <origin>. The tool axis is the +x axis
  of the tool_tip frame; the hammer is vertical when theta2 + theta3 + theta4 = -pi.
  The breaker:* elements are the closed-chain (cylinder) metadata, documented in README.md.
-->
<robot name="thesis_boom" xmlns:breaker="https://github.com/breaker-boom/breaker/urdf/1">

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
  </link>

  <!-- DH row 5: a5 = L6 = 2.45, alpha5 = -pi/2, theta5 = pi/2 (fixed) after a4 = L4 = 0.30 -->
  <joint name="tool" type="fixed">
    <parent link="hammer"/>
    <child link="tool_tip"/>
    <origin xyz="0.3 2.45 0" rpy="-1.5707963267948966 0 1.5707963267948966"/>
  </joint>
  <link name="tool_tip"/>

  <!-- ============ closed-chain metadata (ignored by URDF parsers) ============ -->
  <!-- This file is a plant reconstructing the boom whose controller model is x88_540r: campaigns
       (campaigns/default.toml, plant.real_plants) draw it as a base for that controller only. -->
  <breaker:plant model="x88_540r"/>
  <breaker:tool link="tool_tip" axis="1 0 0"/>

  <breaker:actuator name="slew_motor" kind="motor" joint="slew">
    <breaker:motor displacement="1.6e-4" gear_ratio="100"/>
    <!-- hydraulics of this actuator (README.md, "Hydraulics"); friction in N m and rad/s of the motor shaft -->
    <!-- The slew valve: the thesis blames the slew for most of the error (sec. 4.2): "lag on
         positive openings", negative openings that "track position well during motion, but end
         up with notable steady-state error at rest", the valve's control signal "oscillating
         around zero" (Fig. 4.6, target 35), which feedforward "did smoothen ... while the
         static accuracy remained practically the same"; "most of the poor performance can
         likely be attributed to poorly identified and thus uncompensated deadband of the
         positive opening". Feedforward acts only while the reference moves, so the oscillation
         it smoothed is one during motion, and the static error at rest (untouched by it) is a
         shut valve: the two coexist when the sides differ. So:
         overlap_extend wider than the model's 0.22 (value below): 0.004 of travel uncompensated,
         a dead zone of e = (0.004 / 0.78) Q_n / (D K N) = 0.0067 rad of slew (K = 0.5 1/s,
         D = 1.6e-4 / 2 pi m^3/rad, N = 100), widened by the notch's small flow beyond it: positive
         openings lag, and the slew comes to rest at its edge (3 cm on Y at target 35, whose last
         move is positive);
         overlap_retract 0.172 against 0.18: the negative side overcompensated by 0.008, so any
         negative demand opens the real valve (a relay of that height): negative moves track
         well, and where the reference is slow the slew runs ahead, the demand flips to the
         positive side (shut) and back: the signal oscillates around zero during the move; the
         last kick leaves the slew inside the positive dead zone (static error after negative
         openings, no hunting at rest: the valve stays shut there). Feedforward keeps the demand
         one-signed for most of a move (fewer reversals);
         a short metering notch on the positive side (notch_extend 0.02: the flow near the
         overlap grows quadratically, the lag grows at small openings; from the thesis' reading,
         not fitted to a number);
         flow_gain_extend 0.9, flow_gain_retract 1 (FITTED on target 35's 17 cm with P, the
         direction from the thesis: with feedforward alone "the models of spool flow ... don't
         match with reality what comes to positive control signals of the rotation motor", which
         "cannot follow the desired velocity", sec. 4.1, Fig. 4.3: less flow than modelled on the
         positive side; the negative openings "track position well", so no change there). Target
         35 alone fixes it: 0.8 / 0.9 / 1.0 / 1.4 give 0.178 / 0.171 / 0.166 / 0.153 m there
         (overlap_extend 0.226; 0.167 m at the fitted 0.224).
         The previous plant took 1.4 / 1.3 (more flow than modelled, against Fig. 4.3's
         direction) to bring target 11's error to 17 cm and to make feedforward no better than P:
         fitted on what should validate it. With 0.9 target 11 gives 0.237 m with P (held out,
         misses 30 %) and feedforward is better than P at 35, 11 and 31.
         overlap_extend 0.224 FITTED on the 3 cm at 35 once the flow gain is set (0.223 / 0.224 /
         0.226 give 2.6 / 3.0 / 3.6 cm there). Rejected reading (issue 19): both overlaps
         narrower than compensated hunts at rest, which feedforward cannot smooth.
         Static Y at target 11 (0.3 cm here, issue 19 asks 3): the thesis quotes a static figure
         only for target 35 ("We can see from Fig. 4.7 that the Y-axis has a steady-state error of
         about 3 cm") and, over all targets, a maximum ("the maximum Cartesian steady-state error
         was about 3 centimeters", sec. 5); Fig. 4.5 (target 11) is an image with no number in the
         text. Every slew mechanism at hand acts in slew angle: dead zone, gear play, friction,
         and leakage creep (which needs a load, and the slew axis is vertical: the boom's
         unbalance puts no torque on it on a level base). An angle error d shows on Y as x d,
         x = 1.0 m at 11 and 2.0 m at 35 (cells (1, -1.25) and (2, 0.75)), so at the same angle 11
         shows half of 35's figure; 3 cm at 11 needs 30 mrad there, 15 mrad at 35. The only thing
         that differs between the two is the last move's direction (standby at slew 0: 11 is
         reached slewing negative, 35 positive): 3 cm at both would need the negative side's
         uncompensated dead zone twice the positive's, against the thesis ("the negative openings
         seem to track position well during motion"; "most of the poor performance ... the
         positive opening") and against the oscillation reading above (the negative side's relay).
         Not changed: no physically justified value gives ~3 cm at both radii. -->
    <breaker:valve nominal_flow="1.6667e-3" nominal_pressure_drop="3.5e6" overlap_extend="0.224"
                   overlap_retract="0.172" bandwidth="40" damping="0.8"
                   flow_gain_extend="0.9" flow_gain_retract="1.0" notch_extend="0.02"/>
    <!-- Port volume: 1.5 l of motor, valve block and steel pipe at the oil's modulus; the rest of
         the nominal 4.5 l is the hose through the slew ring (below). -->
    <breaker:chambers dead_volume="1.5e-3" leakage="1e-13"/>
    <!-- Hoses through the slew: 3 l per port (about 6 m of 1" hose). The wall's expansion in
         series with the oil (Merritt 1967, sec. 2.3) at B_h = 250 MPa (two-wire braided hose,
         whose effective modulus is commonly quoted at 0.2-0.7 GPa) gives a port capacitance
         C = 4.5e-3 / 1.0e9 + 3.0e-3 / 2.5e8 = 1.65e-11 m^3/Pa, 3.7 times the rigid lines': the
         slew's hydraulic natural frequency omega^2 = D^2 N^2 (2 / C) / J comes to 9.1 rad/s at
         the thesis' farthest target 31 (J = 9600 kg m^2), 10 rad/s at 35, 15 rad/s at 11: the
         thesis measured a lowest 8.98 rad/s (sec. 4.2: period 0.7 s), against 17-38 rad/s of
         the nominal model. -->
    <breaker:hose volume="3.0e-3" bulk_modulus="2.5e8"/>
    <!-- Slew gear play: slewing ring and pinion with a planetary gearbox, about 0.17 deg at the
         slew (3 mm of tool travel at 1 m radius), within the 0.1-0.3 deg typical of slewing drives.
         It barely changes the thesis figures (tried: 0 and 3 mrad give the same table within
         a few mm): kept because it is real and a controller must live with it. -->
    <breaker:backlash angle="0.003"/>
    <breaker:friction coulomb="20" static="30" stribeck_velocity="1.0" viscous="0.5"/>
  </breaker:actuator>

  <!-- lift cylinder: a = 0.70, b = 1.60, 180/110 mm, 1.30 .. 2.10 m eye to eye -->
  <breaker:actuator name="lift_cylinder" kind="cylinder" joint="lift">
    <breaker:eye end="base" link="slew_housing" xyz="0.136231 0 0.750049"/>
    <breaker:eye end="rod" link="boom" xyz="1.55655 -0.37034 0"/>
    <breaker:bore diameter="0.180"/>
    <breaker:rod diameter="0.110"/>
    <breaker:stroke min="1.30" max="2.10"/>
    <!-- hydraulics of this actuator (README.md, "Hydraulics"); friction in N, m/s -->
    <!-- The lift valve's lowering (retract) side: the boom lowers under its own weight, metered
         out of the loaded piston side at 100-150 bar where the model's flow is rated at 35 bar
         and the thesis' controller had no pressure sensors to scale it (sec. 4); the lowering
         notch opens at 0.185 against the model's 0.20 and passes 1.9 times the nominal flow.
         Together with the tilt (below) this is what lets velocity feedforward drive the tool
         up to 10 cm below its reference during the approach (thesis: "position overshoots of
         up to 10 centimeters occurred on the Z-axis"); with P alone the tool lags above it.
         FITTED, with the tilt's 1.4 below, on target 35's overshoot with feedforward (lift 1.0 /
         1.5 / 1.9 give 8.1 / 9.5 / 10.2 cm there; the physical reading, sqrt(120 bar / 35 bar) =
         1.85 for the orifice's load drop, only bounds it). -->
    <breaker:valve nominal_flow="1.6667e-3" nominal_pressure_drop="3.5e6" overlap_extend="0.20"
                   overlap_retract="0.185" bandwidth="40" damping="0.8" flow_gain_retract="1.9"/>
    <breaker:chambers dead_volume="1.2e-3" leakage="1e-13"/>
    <!-- Load-holding: a boom lifting over people and plant carries counterbalance (over-centre)
         valves on its loaded ports (ISO 8643 asks lowering-control valves of booms; Jelali and
         Kroll 2003, sec. 3.4). The lift's load sits on its piston side, 30-50 bar at the thesis'
         targets and some 100 bar at full reach with the hammer out: crack pressure 1.3 times that,
         130 bar; pilot ratio 4 (the 3-4.5 recommended for booms, whose lowering is prone to the
         valve's instability); fully open 30 bar above crack; sized for the section's 100 l/min at
         7 bar fully open (K = 1.667e-3 / sqrt(7e5)); a damped pilot, 50 ms. Tried as the cause of
         the thesis' approach overshoot: it is not (the meter-in side builds 150 bar while lowering,
         which holds the valve wide open; on stopping it closes within its lag and the boom stops
         within 3 mrad of where it stops without it); the thesis figures move by under 1 mm. -->
    <breaker:counterbalance port="a" pilot_ratio="4" crack_pressure="1.3e7" open_pressure_rise="3.0e6"
                            flow_coefficient="2.0e-6" time_constant="0.05"/>
    <breaker:friction coulomb="5000" static="7500" stribeck_velocity="0.01" viscous="10000"/>
  </breaker:actuator>

  <!-- tilt (arm) cylinder: a = 1.60, b = 0.55, 140/90 mm, 1.25 .. 2.05 m -->
  <breaker:actuator name="tilt_cylinder" kind="cylinder" joint="tilt">
    <breaker:eye end="base" link="boom" xyz="1.22431 0.277837 0"/>
    <breaker:eye end="rod" link="arm" xyz="-0.530292 0.145913 0"/>
    <breaker:bore diameter="0.140"/>
    <breaker:rod diameter="0.090"/>
    <breaker:stroke min="1.25" max="2.05"/>
    <!-- hydraulics of this actuator (README.md, "Hydraulics"); friction in N, m/s -->
    <!-- The tilt valve's extend side (the arm folding down, an overrunning load like the lift's
         lowering): opens at 0.19 against the model's 0.21 and passes 1.4 times the nominal flow.
         The thesis names a flow-model mismatch of the tilt too (Fig. 4.3, sec. 4.1). FITTED with
         the lift's lowering gain on target 35's overshoot with feedforward (1.0 gives 9.2 cm). -->
    <breaker:valve nominal_flow="1.6667e-3" nominal_pressure_drop="3.5e6" overlap_extend="0.19"
                   overlap_retract="0.19" bandwidth="40" damping="0.8" flow_gain_extend="1.4"/>
    <breaker:chambers dead_volume="1.2e-3" leakage="1e-13"/>
    <!-- Load-holding on the tilt's loaded rod side (75-90 bar holding the arm at the thesis'
         targets, some 140 bar at full reach): crack 180 bar, pilot ratio 3, as the lift's otherwise. -->
    <breaker:counterbalance port="b" pilot_ratio="3" crack_pressure="1.8e7" open_pressure_rise="3.0e6"
                            flow_coefficient="2.0e-6" time_constant="0.05"/>
    <breaker:friction coulomb="3500" static="5250" stribeck_velocity="0.01" viscous="10000"/>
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
  </breaker:actuator>

  <!-- CAN message layout of this boom's sensors and valves (file beside this URDF) -->
  <breaker:can dbc="../breaker_canopen.dbc"/>

  <!-- hydraulic circuit (see README.md, "Hydraulics"): 210 bar supply, 230 bar relief, 2 bar tank,
       120 l/min pump shared by all sections, effective bulk modulus 1.0 GPa -->
  <!-- command_delay: the thesis' loop ran at 10 ms on a dSPACE MicroAutoBox driving CAN valves
       (sec. 4): a frame to the valve node, the node's own cycle and the pilot stage's dead time
       make 2-4 cycles; 30 ms taken. -->
  <breaker:hydraulics supply_pressure="21.0e6" tank_pressure="2.0e5" relief_pressure="23.0e6"
                      pump_flow="2.0e-3" bulk_modulus="1.0e9" command_delay="0.03"/>
  <!-- hydraulic hammer: blows per second, percussive reaction amplitude (N), feed force that breaks rock (N) -->
  <breaker:hammer blow_frequency="8" percussive_force="8000" min_feed_force="20000"/>
</robot>
