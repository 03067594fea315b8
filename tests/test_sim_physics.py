"""Validation of the hydraulic simulator against physics formulas, on both booms.

References: the static balance p1 A1 - p2 A2 = J_c^-T G(q); the hydraulic natural frequency
omega_h^2 = B (A1^2 / V1 + A2^2 / V2) / m_eq; conservation of mechanical plus compression
energy; the steady flow of a turbulent orifice pair Q = K_v x sqrt(dp); a tool force mapped to
the actuators through J^T; zero flow inside the valve overlap.
"""

from __future__ import annotations

import dataclasses
import math
import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

import breaker
from breaker.model import NAMESPACE, Cylinder, RotaryMotor
from breaker.model.hydraulics import FrictionParams, Hydraulics, read_hydraulics
from breaker.plants.sim import SimConfig, Simulator
from breaker.signals import Command
from tests.conftest import MAX_JOINTS, unit_cube

# ------------------------------------------------------------------------------------ helpers


def damped(hyd: Hydraulics, cylinder_viscous: float, motor_viscous: float, boom: breaker.Boom) -> Hydraulics:
    """The same hydraulics with Coulomb and static friction removed and strong viscous damping."""
    acts = []
    for spec, act in zip(boom.actuators, hyd.actuators, strict=True):
        visc = motor_viscous if isinstance(spec, RotaryMotor) else cylinder_viscous
        fr = FrictionParams(0.0, 0.0, act.friction.stribeck_velocity, visc, act.friction.smoothing_velocity)
        acts.append(dataclasses.replace(act, friction=fr))
    return dataclasses.replace(hyd, actuators=tuple(acts))


def welded(boom: breaker.Boom, joint: str, q: np.ndarray) -> breaker.Boom:
    """The boom with every joint but ``joint`` and the slew welded (made fixed) at ``q``.

    The slew stays free (its valve closed): it is inertially decoupled from the boom-plane
    joints of both booms, and the model layer needs two joints.
    """
    ET.register_namespace("breaker", NAMESPACE)
    root = ET.fromstring(boom.description.xml)
    keep = {joint, boom.joint_names[next(a.index for a in boom.actuators if isinstance(a, RotaryMotor))]}
    for el in root.findall("joint"):
        name = el.get("name")
        if el.get("type") == "fixed" or name in keep:
            continue
        angle = float(q[boom.joint_names.index(str(name))])
        origin = el.find("origin")
        if origin is None:
            origin = ET.SubElement(el, "origin")
        rpy = [float(x) for x in origin.get("rpy", "0 0 0").split()]
        axis_el = el.find("axis")
        axis = np.array([float(x) for x in (axis_el.get("xyz", "1 0 0") if axis_el is not None else "1 0 0").split()])
        rot = pin.rpy.rpyToMatrix(*rpy) @ pin.exp3(axis / np.linalg.norm(axis) * angle)
        origin.set("rpy", " ".join(repr(float(x)) for x in pin.rpy.matrixToRpy(rot)))
        el.set("type", "fixed")
        for tag in ("axis", "limit"):
            sub = el.find(tag)
            if sub is not None:
                el.remove(sub)
    for act in root.findall(f"{{{NAMESPACE}}}actuator"):
        if act.get("joint") not in keep:
            root.remove(act)
    return breaker.Boom.from_xml(ET.tostring(root, encoding="unicode"))


def crossings_frequency(t: np.ndarray, s: np.ndarray) -> float:
    """Angular frequency (rad/s) of an oscillation from its mean-level crossings."""
    s = s - s.mean()
    idx = np.flatnonzero(np.sign(s[:-1]) * np.sign(s[1:]) < 0)
    times = t[idx] - s[idx] * (t[idx + 1] - t[idx]) / (s[idx + 1] - s[idx])
    assert len(times) >= 5, "too few oscillations to measure"
    half_period = float(np.mean(np.diff(times)))
    return math.pi / half_period


def compression_energy(p: np.ndarray, vol: np.ndarray, p0: np.ndarray, vol0: np.ndarray, bulk: float, motor: np.ndarray) -> float:
    """Energy stored in the oil since the reference state (J).

    A chamber whose volume changes (cylinder) follows p = p0 - B ln(V / V0), so its energy is
    -int p dV = B (V0 - V) + p0 V0 - p V. A constant-volume chamber (motor port) fed by the
    displacement flow stores (p - p0) p0 V / B + (p - p0)^2 V / (2 B).
    """
    cyl = bulk * (vol0 - vol) + p0 * vol0 - p * vol
    dp = p - p0
    mot = dp * p0 * vol / bulk + dp * dp * vol / (2.0 * bulk)
    return float(np.sum(np.where(motor, mot, cyl)))


def named(boom: breaker.Boom, name: str) -> int:
    """Index of the actuator ``name``, or of the first of its twins (``name_left``, ``name_right``)."""
    return next(k for k, n in enumerate(boom.actuator_names) if n == name or n.startswith(name + "_"))


def twins(one: breaker.Boom, joint: str) -> list[int]:
    """Rows of the actuators that drive ``joint`` (two for twin cylinders)."""
    return [k for k, a in enumerate(one.actuators) if a.joint == joint]


def posture(boom: breaker.Boom, u: np.ndarray) -> np.ndarray:
    """A configuration 15 % inside the joint limits from a point of the unit cube (its first
    ``nq`` coordinates)."""
    return boom.q_lower + (0.15 + 0.7 * np.asarray(u)[: boom.nq]) * (boom.q_upper - boom.q_lower)


#: Joint speeds (rad/s) that move every actuator by about a millimetre (or a milliradian of
#: slew) over the energy tests, per joint from the slew out (cut to a boom's joints).
NUDGE = np.array([5e-3, 1e-2, 1.5e-2, 2e-2, 2e-2, 2e-2])


QUIET = SimConfig(friction=False, leakage=False, ideal_sensors=True, grid=False)

# ------------------------------------------------------------------------------------ static hold


@settings(max_examples=4, deadline=None)
@given(u=unit_cube(MAX_JOINTS))
def test_static_hold_pressures_balance_gravity(boom: breaker.Boom, u: np.ndarray) -> None:
    q0 = posture(boom, u)
    assume(boom.tool_position(q0)[2] > 0.5)
    hyd = damped(read_hydraulics(boom.description), 3.0e6, 30.0, boom)
    sim = Simulator(boom, SimConfig(leakage=False, ideal_sensors=True), hydraulics=hyd, q0=q0, initial_pressures="tank")
    for _ in range(800):
        sim.advance()
    sample = sim.read()
    truth = sim.truth
    assert np.max(np.abs(truth.v)) < 1e-5
    f_sim = sample.p1 * boom.area_1 - sample.p2 * boom.area_2
    f_ref = boom.actuator_forces(sample.q, boom.gravity(sample.q))  # J_c^-T G(q)
    assert np.allclose(f_sim, f_ref, rtol=1e-3, atol=20.0), (f_sim, f_ref)


# ------------------------------------------------------------------------------------ natural frequency


@pytest.mark.parametrize("name", ["lift_cylinder", "tilt_cylinder", "breaker_cylinder"])
@pytest.mark.parametrize("fraction", [0.2, 0.5, 0.8])
def test_cylinder_natural_frequency(boom: breaker.Boom, name: str, fraction: float) -> None:
    k = named(boom, name)
    act = boom.actuators[k]
    assert isinstance(act, Cylinder)
    q = boom.neutral()
    i = act.index
    q[i] = boom.q_lower[i] + fraction * (boom.q_upper[i] - boom.q_lower[i])
    one = welded(boom, act.joint, q)
    qj = np.array([q[0], q[i]])
    hyd = read_hydraulics(one.description)
    rows = twins(one, act.joint)  # twin cylinders are springs in parallel, sharing the load
    c_all = one.strokes(qj)
    k_joint = 0.0
    for r in rows:
        cyl, ch = one.actuators[r], hyd.actuators[r].chambers
        assert isinstance(cyl, Cylinder)
        v1 = ch.dead_volume_a + cyl.area_piston * (float(c_all[r]) - cyl.lower)
        v2 = ch.dead_volume_b + cyl.area_rod * (cyl.upper - float(c_all[r]))
        k_h = hyd.bulk_modulus * (cyl.area_piston**2 / v1 + cyl.area_rod**2 / v2)
        k_joint += k_h * float(one.actuator_jacobian(qj)[r, 1]) ** 2
    jc = float(one.actuator_jacobian(qj)[rows[0], 1])
    # linearised M dq'' = (J_c' F0 - G') dq - k_h J_c^2 dq about the holding force F0 = G / J_c:
    # the oil columns plus the gravity torque's and the lever's change (central differences)
    h = 1e-6

    def at(x: float) -> tuple[float, float]:
        qx = np.array([q[0], x])
        return float(one.gravity(qx)[1]), float(one.actuator_jacobian(qx)[rows[0], 1])

    (g_m, j_m), (g_p, j_p) = at(q[i] - h), at(q[i] + h)
    f0 = float(one.gravity(qj)[1]) / (jc * len(rows))  # identical twins carry equal shares
    k_joint += (g_p - g_m) / (2 * h) - len(rows) * (j_p - j_m) / (2 * h) * f0
    omega = math.sqrt(k_joint / float(one.mass_matrix(qj)[1, 1]))
    # ring from an initial velocity that moves the piston about 0.2 mm
    step = QUIET.physics_step
    cfg = dataclasses.replace(QUIET, hold_low_pressure=5e6)
    sim = Simulator(one, cfg, q0=qj, v0=[0.0, 2e-4 * omega / jc], control_period=step)
    t, s = [], []
    for _ in range(round(1.0 / step)):
        sim.advance()
        truth = sim.truth
        t.append(truth.time)
        s.append(truth.strokes[rows[0]])
    measured = crossings_frequency(np.array(t), np.array(s))
    # within 1 % on the DH booms; pc_pedestal's tilt (4.35 t of arm and hammer) at 0.8 of its range
    # rings 1.5 % above the linearised reference
    assert measured == pytest.approx(omega, rel=0.02), (measured, omega)


def test_slew_motor_natural_frequency(boom: breaker.Boom) -> None:
    k = next(k for k, a in enumerate(boom.actuators) if isinstance(a, RotaryMotor))
    motor = boom.actuators[k]
    assert isinstance(motor, RotaryMotor)
    hyd = read_hydraulics(boom.description)
    ch = hyd.actuators[k].chambers
    q = boom.neutral()
    area = motor.displacement_rad  # shaft "area" D / (2 pi)
    m_eq = float(boom.mass_matrix(q)[motor.index, motor.index]) / motor.gear_ratio**2
    omega = math.sqrt(hyd.bulk_modulus * (area**2 / ch.dead_volume_a + area**2 / ch.dead_volume_b) / m_eq)
    v0 = np.zeros(boom.nq)
    v0[motor.index] = 2e-3
    step = QUIET.physics_step
    sim = Simulator(boom, dataclasses.replace(QUIET, hold_low_pressure=5e6), q0=q, v0=v0, control_period=step)
    t, s = [], []
    for _ in range(round(2.0 / step)):
        sim.advance()
        truth = sim.truth
        t.append(truth.time)
        s.append(truth.q[motor.index])
    measured = crossings_frequency(np.array(t), np.array(s))
    # within 1 % on the DH booms; pc_pedestal's tilt (4.35 t of arm and hammer) at 0.8 of its range
    # rings 1.5 % above the linearised reference
    assert measured == pytest.approx(omega, rel=0.02), (measured, omega)


# ------------------------------------------------------------------------------------ energy


@settings(max_examples=3, deadline=None)
@given(
    u=unit_cube(MAX_JOINTS),
    w=st.lists(st.floats(-1.0, 1.0), min_size=MAX_JOINTS, max_size=MAX_JOINTS).map(np.array),
)
def test_energy_is_conserved_with_valves_closed(boom: breaker.Boom, u: np.ndarray, w: np.ndarray) -> None:
    q0 = posture(boom, u)
    assume(boom.tool_position(q0)[2] > 0.5)
    w = w[: boom.nq]
    assume(np.max(np.abs(w)) > 0.3)
    v0 = w * NUDGE[: boom.nq]
    hyd = read_hydraulics(boom.description)
    sim = Simulator(boom, dataclasses.replace(QUIET, hold_low_pressure=4e6), q0=q0, v0=v0)
    motor = np.array([isinstance(a, RotaryMotor) for a in boom.actuators] * 2)
    model, data = boom.model, boom.model.createData()

    def state() -> tuple[float, np.ndarray, np.ndarray]:
        truth = sim.truth
        mech = pin.computeKineticEnergy(model, data, truth.q, truth.v) + pin.computePotentialEnergy(model, data, truth.q)
        va, vb = sim.chamber_volumes()
        return float(mech), np.concatenate([truth.p1, truth.p2]), np.concatenate([va, vb])

    mech0, p0, vol0 = state()
    kinetic0 = 0.5 * v0 @ boom.mass_matrix(q0) @ v0
    errors = []
    for _ in range(300):
        sim.advance()
        mech, p, vol = state()
        assert np.all(p > hyd.tank_pressure) and np.all(p < hyd.relief_pressure)  # no valve opened
        errors.append(mech + compression_energy(p, vol, p0, vol0, hyd.bulk_modulus, motor) - mech0)
    assert max(abs(e) for e in errors) < 1e-3 * kinetic0 + 1e-5, (max(errors), min(errors), kinetic0)


# ------------------------------------------------------------------------------------ flow


def orifice_speed(a_in: float, a_out: float, k: float, ps: float, pt: float, load: float, pump: float) -> float:
    """Steady speed of a cylinder fed through one orifice and drained through another.

    a_in v = k sqrt(ps - p_in), a_out v = k sqrt(p_out - pt), p_in a_in - p_out a_out = load;
    the pump flow caps a_in v.
    """
    v = math.sqrt(max(a_in * ps - a_out * pt - load, 0.0) * k * k / (a_in**3 + a_out**3))
    return min(v, pump / a_in)


@pytest.mark.parametrize("name", ["lift_cylinder", "tilt_cylinder", "breaker_cylinder"])
@pytest.mark.parametrize("spool", [1.0, 0.55, -1.0, -0.55])
def test_open_valve_moves_a_cylinder_at_the_orifice_flow(boom: breaker.Boom, name: str, spool: float) -> None:
    k = named(boom, name)
    act = boom.actuators[k]
    geometry = act.triangle or act.linkage if isinstance(act, Cylinder) else None
    assert geometry is not None
    # start a quarter into the stroke, on the side the spool moves away from
    c_start = act.lower + (0.25 if spool > 0 else 0.75) * (act.upper - act.lower)
    q = boom.neutral()
    q[act.index] = geometry.joint_angle(c_start)
    q = np.clip(q, boom.q_lower + 1e-6, boom.q_upper - 1e-6)
    one = welded(boom, act.joint, q)
    hyd = read_hydraulics(one.description)
    valve = hyd.actuators[1].valve
    rows = twins(one, act.joint)  # twins: every valve of the joint open alike, sharing the pump
    sim = Simulator(one, dataclasses.replace(QUIET, gravity=False), q0=[q[0], q[act.index]])  # no load
    command = np.zeros(len(one.actuators))
    command[rows] = spool
    sim.write(Command(command, enable=True))
    c_mid = 0.5 * (act.lower + act.upper)
    speeds = []
    k_open = valve.flow_coefficient * abs(valve.opening(spool))
    a1, a2 = act.area_piston, act.area_rod
    pump = hyd.pump_flow / len(rows)
    if spool > 0:
        expected = orifice_speed(a1, a2, k_open, hyd.supply_pressure, hyd.tank_pressure, 0.0, pump)
    else:
        expected = -orifice_speed(a2, a1, k_open, hyd.supply_pressure, hyd.tank_pressure, 0.0, pump)
    # long enough to cover the quarter stroke to mid-stroke twice over at that speed
    horizon = 0.4 + 2.0 * 0.25 * (act.upper - act.lower) / abs(expected)
    for _ in range(max(400, round(horizon / sim.control_period))):
        sim.advance()
        truth = sim.truth
        if sim.time > 0.4 and (truth.strokes[1] - c_mid) * np.sign(spool) > -0.05 * (act.upper - act.lower):
            speeds.append(truth.stroke_rates[1])
        if len(speeds) >= 5:
            break
    assert len(speeds) >= 5, "the cylinder did not reach mid-stroke"
    assert float(np.mean(speeds)) == pytest.approx(expected, rel=0.03)
    assert np.std(speeds) < 0.03 * abs(expected)  # steady


def test_open_valve_turns_the_unloaded_slew_motor_at_the_orifice_flow(boom: breaker.Boom) -> None:
    k = next(k for k, a in enumerate(boom.actuators) if isinstance(a, RotaryMotor))
    motor = boom.actuators[k]
    assert isinstance(motor, RotaryMotor)
    hyd = read_hydraulics(boom.description)
    valve = hyd.actuators[k].valve
    spool = np.zeros(len(boom.actuators))
    spool[k] = -0.6
    sim = Simulator(boom, QUIET)
    sim.write(Command(spool, enable=True))
    for _ in range(100):
        sim.advance()
    # no load: both edges see half the supply-to-tank drop, in series
    flow = valve.flow_coefficient * abs(valve.opening(-0.6)) * math.sqrt(0.5 * (hyd.supply_pressure - hyd.tank_pressure))
    flow = min(flow, hyd.pump_flow)
    expected = -flow / motor.displacement_rad / motor.gear_ratio
    assert sim.truth.v[motor.index] == pytest.approx(expected, rel=0.03)


# ------------------------------------------------------------------------------------ tool force


def test_tool_force_appears_in_the_pressures(boom: breaker.Boom) -> None:
    hyd = damped(read_hydraulics(boom.description), 3.0e6, 30.0, boom)
    force = np.array([2000.0, 1500.0, -12000.0])
    sim = Simulator(boom, SimConfig(leakage=False, ideal_sensors=True), hydraulics=hyd)
    sim.set_tool_force(force)
    for _ in range(800):
        sim.advance()
    sample = sim.read()
    q = sample.q
    f_c = sample.p1 * boom.area_1 - sample.p2 * boom.area_2
    # J_c^T f_c + J^T F = G  ->  the task force F_x = J_x^-T (J_c^T f_c - G) seen from the boom
    wrench = boom.tool_wrench(q, boom.gravity(q) - boom.actuator_jacobian(q).T @ f_c)
    assert np.allclose(wrench[:3], force, rtol=0, atol=0.005 * np.linalg.norm(force)), wrench
    assert abs(wrench[3]) < 0.005 * np.linalg.norm(force)
    f_ref = boom.actuator_forces(q, boom.gravity(q) - boom.tool_jacobian(q).T @ force)
    assert np.allclose(f_c, f_ref, rtol=1e-3, atol=20.0)


# ------------------------------------------------------------------------------------ deadband


def test_spool_inside_the_overlap_moves_nothing(boom: breaker.Boom) -> None:
    hyd = read_hydraulics(boom.description)
    ext = np.array([a.valve.overlap_extend for a in hyd.actuators])
    ret = np.array([a.valve.overlap_retract for a in hyd.actuators])
    signs = np.array([1.0, -1.0] * (len(ext) // 2) + [1.0] * (len(ext) % 2))

    def run(spool: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        sim = Simulator(boom, SimConfig(ideal_sensors=True))
        sim.write(Command(spool, enable=True))
        for _ in range(150):
            sim.advance()
        truth = sim.truth
        return truth.q, np.concatenate([truth.p1, truth.p2])

    q_ref, p_ref = run(np.zeros(len(ext)))
    for sign in (1.0, -1.0):
        s = sign * signs
        inside = np.where(s > 0, 0.9 * ext, -0.9 * ret)
        q_in, p_in = run(inside)
        assert np.array_equal(q_in, q_ref) and np.array_equal(p_in, p_ref)
        outside = np.where(s > 0, ext + 0.3, -(ret + 0.3))
        q_out, _ = run(outside)
        assert np.all(np.abs(q_out - q_ref) > 1e-3), q_out - q_ref


# ------------------------------------------------------------------------------------ pump and relief


def test_open_sections_share_the_pump_flow(boom: breaker.Boom) -> None:
    hyd = read_hydraulics(boom.description)
    q = boom.neutral()
    spool = np.zeros(len(boom.actuators))
    for k, act in enumerate(boom.actuators):
        if isinstance(act, Cylinder) and act.triangle is not None:
            q[act.index] = act.triangle.joint_angle(act.lower + 0.75 * (act.upper - act.lower))
            spool[k] = -1.0  # retract: fed on the rod side, no cavitation without load
    q = np.clip(q, boom.q_lower + 1e-6, boom.q_upper - 1e-6)
    sim = Simulator(boom, dataclasses.replace(QUIET, gravity=False), q0=q)
    sim.write(Command(spool, enable=True))
    open_ = spool < 0
    supplied = []
    for i in range(100):
        sim.advance()
        if i >= 20:  # the boom rings as the sections share the flow: average over 0.8 s
            supplied.append(float(np.sum(boom.area_2[open_] * -sim.truth.stroke_rates[open_])))
    truth = sim.truth
    assert np.all(truth.stroke_rates[open_] < 0.0)
    assert np.all(truth.strokes[open_] > np.array(boom.c_lower)[open_])
    # the open sections ask for more than the pump gives: together they get just that
    demand = 0.0
    for k in np.flatnonzero(open_):
        act = boom.actuators[k]
        assert isinstance(act, Cylinder)
        valve = hyd.actuators[k].valve
        demand += act.area_rod * orifice_speed(
            act.area_rod, act.area_piston, valve.flow_coefficient, hyd.supply_pressure, hyd.tank_pressure, 0.0, np.inf
        )
    assert demand > 1.2 * hyd.pump_flow
    assert float(np.mean(supplied)) == pytest.approx(hyd.pump_flow, rel=0.03)


@pytest.mark.parametrize("overload", [0.9, 1.1])
def test_relief_valve_holds_below_its_setting_and_yields_above(boom: breaker.Boom, overload: float) -> None:
    k = next(k for k, a in enumerate(boom.actuators) if a.joint == "lift")
    act = boom.actuators[k]
    assert isinstance(act, Cylinder)
    q = boom.neutral()
    one = welded(boom, act.joint, q)
    qj = np.array([q[0], q[act.index]])
    hyd = damped(read_hydraulics(one.description), 3.0e6, 30.0, one)
    # the downward tool force that asks the lift's piston side for `overload` x the relief setting
    jz = one.tool_jacobian(qj)[2]
    g = one.gravity(qj)
    f_g = one.actuator_forces(qj, g)[1]
    f_unit = one.actuator_forces(qj, jz)[1]  # piston force per newton of downward tool force
    target = overload * hyd.relief_pressure * act.area_piston - hyd.tank_pressure * act.area_rod
    push = (target - f_g) / f_unit
    assert push > 0.0
    cfg = SimConfig(leakage=False, ideal_sensors=True, grid=False, hold_low_pressure=hyd.tank_pressure)
    sim = Simulator(one, cfg, hydraulics=hyd, q0=qj)
    sim.set_tool_force([0.0, 0.0, -push])
    for _ in range(150):
        sim.advance()
    truth = sim.truth
    if overload < 1.0:
        assert abs(truth.stroke_rates[1]) < 1e-4
        assert truth.p1[1] < hyd.relief_pressure
    else:
        # yielding: the relief passes the pump flow at relief_override above its setting
        k_relief = hyd.pump_flow / cfg.relief_override
        assert truth.p1[1] > hyd.relief_pressure
        expected = -k_relief * (truth.p1[1] - hyd.relief_pressure) / act.area_piston
        assert truth.stroke_rates[1] == pytest.approx(expected, rel=0.05)


def test_the_default_step_is_converged_for_moderate_valve_commands(boom: breaker.Boom) -> None:
    """Against a ten times finer step: under 2 mm over a 15 cm move, under 5 bar."""
    m = len(boom.actuators)
    # the same joint directions on every boom (a pull-type cylinder extends to turn its joint back)
    jc = boom.actuator_jacobian(boom.neutral())
    joint = [a.index for a in boom.actuators]  # twins get their joint's command
    sign = np.sign(jc[np.arange(m), joint])
    runs = []
    for step in (SimConfig().physics_step, SimConfig().physics_step / 10):
        sim = Simulator(boom, SimConfig(ideal_sensors=True, physics_step=step))
        tool, p = [], []
        for i in range(300):
            if i == 10:
                sim.write(Command(sign * np.array([0.35, 0.4, -0.35, 0.4, 0.4])[joint], enable=True))
            if i == 110:
                sim.write(Command(sign * np.array([-0.35, -0.3, 0.4, -0.4, -0.4])[joint], enable=True))
            if i == 200:
                sim.write(Command(np.zeros(m), enable=True))
            sim.advance()
            tool.append(sim.truth.tool_position)
            p.append(np.concatenate([sim.truth.p1, sim.truth.p2]))
        runs.append((np.array(tool), np.array(p)))
    (tool_a, p_a), (tool_b, p_b) = runs
    assert np.linalg.norm(tool_b[-1] - tool_b[0]) > 0.09  # a real move (9.5 cm on ql_twin's 48 l/min lift valves)
    assert np.max(np.linalg.norm(tool_a - tool_b, axis=1)) < 0.002
    assert np.max(np.abs(p_a - p_b)) < 5e5


def spanning_two_joints(boom: breaker.Boom) -> breaker.Boom:
    """The boom with its last cylinder's base eye moved one link up (same place at neutral).

    The cylinder then spans two joints: no closed form, a full J_c row, the general step.
    """
    ET.register_namespace("breaker", NAMESPACE)
    root = ET.fromstring(boom.description.xml)
    cyl = [c for c in boom.cylinders if c.linkage is None][-1]  # a linkage's eyes stay on its links
    q = boom.neutral()
    pin.framesForwardKinematics(boom.model, boom.data, q)
    world = boom.data.oMf[cyl.base_frame].translation
    parent = boom.description.parent_map()[cyl.base_link][1]
    local = boom.data.oMf[boom.model.getFrameId(parent)].actInv(world)
    for act in root.findall(f"{{{NAMESPACE}}}actuator"):
        if act.get("name") != cyl.name:
            continue
        for eye in act.findall(f"{{{NAMESPACE}}}eye"):
            if eye.get("end") == "base":
                eye.set("link", parent)
                eye.set("xyz", " ".join(repr(float(x)) for x in local))
        stroke = act.find(f"{{{NAMESPACE}}}stroke")
        assert stroke is not None
        stroke.set("min", repr(0.5 * cyl.lower))
        stroke.set("max", repr(2.0 * cyl.upper))
    return breaker.Boom.from_xml(ET.tostring(root, encoding="unicode"))


def test_general_step_for_a_cylinder_spanning_two_joints(boom: breaker.Boom) -> None:
    two = spanning_two_joints(boom)
    row = two.actuators.index([c for c in two.cylinders if c.linkage is None][-1])
    assert two.actuators[row].triangle is None  # type: ignore[attr-defined]
    jc = two.actuator_jacobian(two.neutral())
    assert np.count_nonzero(np.abs(jc[row]) > 1e-9) == 2
    # static hold
    hyd = damped(read_hydraulics(two.description), 3.0e6, 30.0, two)
    sim = Simulator(two, SimConfig(leakage=False, ideal_sensors=True), hydraulics=hyd, initial_pressures="tank")
    for _ in range(800):
        sim.advance()
    s = sim.read()
    f_sim = s.p1 * two.area_1 - s.p2 * two.area_2
    assert np.allclose(f_sim, two.actuator_forces(s.q, two.gravity(s.q)), rtol=1e-3, atol=20.0)
    # energy with valves closed
    v0 = NUDGE[: two.nq] * np.array([1.0, 1.0, -1.0, 1.0, -1.0, 1.0])[: two.nq]
    sim = Simulator(two, dataclasses.replace(QUIET, hold_low_pressure=4e6), v0=v0)
    motor = np.array([isinstance(a, RotaryMotor) for a in two.actuators] * 2)
    model, data = two.model, two.model.createData()

    def energy(p0: np.ndarray, vol0: np.ndarray) -> float:
        t = sim.truth
        va, vb = sim.chamber_volumes()
        mech = pin.computeKineticEnergy(model, data, t.q, t.v) + pin.computePotentialEnergy(model, data, t.q)
        return float(mech) + compression_energy(np.concatenate([t.p1, t.p2]), np.concatenate([va, vb]), p0, vol0, hyd.bulk_modulus, motor)

    t0 = sim.truth
    p0 = np.concatenate([t0.p1, t0.p2])
    vol0 = np.concatenate(sim.chamber_volumes())
    e0 = energy(p0, vol0)
    kinetic0 = 0.5 * v0 @ two.mass_matrix(two.neutral()) @ v0
    worst = 0.0
    for _ in range(200):
        sim.advance()
        worst = max(worst, abs(energy(p0, vol0) - e0))
    assert worst < 1e-3 * kinetic0 + 1e-5


def test_internal_leakage_lets_a_loaded_motor_creep(boom: breaker.Boom) -> None:
    """Closed ports, a steady torque: the leakage flow C_L dp is the displacement flow A w."""
    k = next(k for k, a in enumerate(boom.actuators) if isinstance(a, RotaryMotor))
    motor = boom.actuators[k]
    assert isinstance(motor, RotaryMotor)
    hyd = read_hydraulics(boom.description)
    leak = hyd.actuators[k].chambers.leakage
    force = np.array([0.0, 4000.0, 0.0])  # sideways at the tool: a slew torque
    q = boom.neutral()
    torque = float((boom.tool_jacobian(q).T @ force)[motor.index])
    cfg = SimConfig(ideal_sensors=True, hold_low_pressure=5e6)
    damp = damped(hyd, 3.0e6, 30.0, boom)  # viscous only: the ringing dies, the creep stays
    sim = Simulator(boom, cfg, q0=q, hydraulics=damp)
    sim.set_tool_force(force)
    for _ in range(300):  # let the ringing settle into the creep
        sim.advance()
    q1, t1 = sim.truth.q[motor.index], sim.time
    for _ in range(200):
        sim.advance()
    rate = (sim.truth.q[motor.index] - q1) / (sim.time - t1)
    area = motor.displacement_rad
    dp = torque / (motor.gear_ratio * area)  # port pressure difference carrying the torque
    expected = leak * dp / area / motor.gear_ratio  # joint speed, towards the torque
    assert rate == pytest.approx(expected, rel=0.05)
