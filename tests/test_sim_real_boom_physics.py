"""The physics a real boom has beyond the nominal model, each against a closed form.

References: the orifice law with a notched opening (area ``d^2 / (2 w)`` over the notch, then
``d - w / 2``, normalised at full travel) and a per-direction flow gain, for the unloaded slew
motor (both edges in series at half the supply-to-tank drop); the hydraulic natural frequency
``omega^2 = D^2 N^2 (1 / C_A + 1 / C_B) / J`` with the capacitance ``C = V / B + V_h / B_h`` of
oil and hose wall in series (Merritt 1967); the free flight of a joint across its gear play
(``b / (2 v0)`` from the centre, ``b / |v|`` across); the transport delay as an exact shift of
the spool trace; a counterbalance valve's opening against its pilot pressure and area ratio,
its pilot's first-order lag, turbulent orifices in series, and its load holding.
"""

from __future__ import annotations

import dataclasses
import math
import re

import numpy as np
import pytest

import breaker
from breaker.errors import ModelError
from breaker.model import RotaryMotor
from breaker.model.hydraulics import HoseParams, Hydraulics, ValveParams, read_hydraulics
from breaker.plants.sim import SimConfig, Simulator
from breaker.signals import Command

QUIET = SimConfig(friction=False, leakage=False, ideal_sensors=True, grid=False)


@pytest.fixture(scope="module")
def x88() -> breaker.Boom:
    return breaker.load_boom("x88_540r")


def slew(boom: breaker.Boom) -> tuple[int, RotaryMotor]:
    k = next(k for k, a in enumerate(boom.actuators) if isinstance(a, RotaryMotor))
    motor = boom.actuators[k]
    assert isinstance(motor, RotaryMotor)
    return k, motor


def with_actuator(hyd: Hydraulics, k: int, **changes: object) -> Hydraulics:
    acts = list(hyd.actuators)
    acts[k] = dataclasses.replace(acts[k], **changes)  # type: ignore[arg-type]
    return dataclasses.replace(hyd, actuators=tuple(acts))


def notched_opening(d: float, w: float, overlap: float) -> float:
    """The notched opening written out: quadratic area over the notch, linear after, 1 at full travel."""
    if d <= 0.0:
        return 0.0
    area = d * d / (2.0 * w) if d < w else d - w / 2.0
    return area / (1.0 - overlap - w / 2.0)


# ------------------------------------------------------------------------------------ valve


@pytest.mark.parametrize("spool", [0.27, 0.5, -0.25, -0.4])
def test_notched_valve_with_per_direction_gain_turns_the_slew_at_the_orifice_flow(x88: breaker.Boom, spool: float) -> None:
    k, motor = slew(x88)
    hyd = read_hydraulics(x88.description)
    v0 = hyd.actuators[k].valve
    valve = dataclasses.replace(v0, flow_gain_extend=0.7, flow_gain_retract=1.3, notch_extend=0.1, notch_retract=0.05)
    hyd = with_actuator(hyd, k, valve=valve)
    u = np.zeros(x88.nq)
    u[k] = spool
    # start from the steady free-running pressures (half the drop on each edge): a small opening
    # would take seconds to fill the motor's large port volumes
    q0 = x88.neutral()
    q0[motor.index] = -math.copysign(2.0, spool)  # room to run before the slew's limit
    hold = Simulator(x88, QUIET, hydraulics=hyd, q0=q0).truth
    p1, p2 = np.array(hold.p1), np.array(hold.p2)
    p1[k] = p2[k] = 0.5 * (hyd.supply_pressure + hyd.tank_pressure)
    sim = Simulator(x88, QUIET, hydraulics=hyd, q0=q0, initial_pressures=(p1, p2))
    sim.write(Command(u, enable=True))
    for _ in range(200):
        sim.advance()
    q_a, t_a = float(sim.truth.q[motor.index]), sim.time
    for _ in range(400):  # the mean speed over many periods of the lightly damped ringing
        sim.advance()
    speed = (float(sim.truth.q[motor.index]) - q_a) / (sim.time - t_a)
    if spool > 0:
        opening, gain = notched_opening(spool - v0.overlap_extend, 0.1, v0.overlap_extend), 0.7
    else:
        opening, gain = notched_opening(-spool - v0.overlap_retract, 0.05, v0.overlap_retract), 1.3
    assert valve.opening(spool) == pytest.approx(math.copysign(opening, spool), rel=1e-12)
    flow = gain * valve.flow_coefficient * opening * math.sqrt(0.5 * (hyd.supply_pressure - hyd.tank_pressure))
    expected = math.copysign(min(flow, hyd.pump_flow), spool) / motor.displacement_rad / motor.gear_ratio
    assert speed == pytest.approx(expected, rel=0.03)


def test_notch_is_continuous_and_keeps_full_opening() -> None:
    valve = ValveParams(1e-3, 35e5, 0.2, 0.3, 40.0, 0.8, notch_extend=0.15, notch_retract=0.1)
    w = 0.15
    eps = 1e-9
    assert valve.opening(0.2 + w - eps) == pytest.approx(valve.opening(0.2 + w + eps), abs=1e-8)
    slope_in = (valve.opening(0.2 + w - eps) - valve.opening(0.2 + w - 2 * eps)) / eps
    slope_out = (valve.opening(0.2 + w + 2 * eps) - valve.opening(0.2 + w + eps)) / eps
    assert slope_in == pytest.approx(slope_out, rel=1e-4)
    assert valve.opening(1.0) == pytest.approx(1.0)
    assert valve.opening(-1.0) == pytest.approx(-1.0)
    assert valve.opening(0.2) == 0.0
    with pytest.raises(ModelError):
        ValveParams(1e-3, 35e5, 0.2, 0.3, 40.0, 0.8, notch_extend=0.8)
    with pytest.raises(ModelError):
        ValveParams(1e-3, 35e5, 0.2, 0.3, 40.0, 0.8, flow_gain_retract=0.0)


# ------------------------------------------------------------------------------------ hoses


@pytest.mark.parametrize(("hose_volume", "hose_modulus"), [(3.0e-3, 2.5e8), (1.0e-3, 8.0e8)])
def test_hose_compliance_lowers_the_slew_natural_frequency_to_the_closed_form(
    x88: breaker.Boom, hose_volume: float, hose_modulus: float
) -> None:
    k, motor = slew(x88)
    hyd = read_hydraulics(x88.description)
    hyd = with_actuator(hyd, k, hose=HoseParams(hose_volume, hose_volume, hose_modulus))
    ch = hyd.actuators[k].chambers
    c_a = (ch.dead_volume_a + hose_volume) / hyd.bulk_modulus + hose_volume / hose_modulus
    c_b = (ch.dead_volume_b + hose_volume) / hyd.bulk_modulus + hose_volume / hose_modulus
    q = x88.neutral()
    inertia = float(x88.mass_matrix(q)[motor.index, motor.index])
    area = motor.displacement_rad
    omega = math.sqrt(area**2 * motor.gear_ratio**2 * (1.0 / c_a + 1.0 / c_b) / inertia)
    omega_rigid = math.sqrt(
        hyd.bulk_modulus * area**2 * motor.gear_ratio**2 * (1.0 / ch.dead_volume_a + 1.0 / ch.dead_volume_b) / inertia
    )
    assert omega < 0.9 * omega_rigid  # the hose matters
    v0 = np.zeros(x88.nq)
    v0[motor.index] = 2e-3
    step = QUIET.physics_step
    sim = Simulator(x88, dataclasses.replace(QUIET, hold_low_pressure=5e6), q0=q, v0=v0, hydraulics=hyd, control_period=step)
    t, s = [], []
    for _ in range(round(3.0 / step)):
        sim.advance()
        t.append(sim.time)
        s.append(sim.truth.q[motor.index])
    tt, ss = np.array(t), np.array(s) - np.mean(s)
    idx = np.flatnonzero(np.sign(ss[:-1]) * np.sign(ss[1:]) < 0)
    times = tt[idx] - ss[idx] * (tt[idx + 1] - tt[idx]) / (ss[idx + 1] - ss[idx])
    assert len(times) >= 5
    measured = math.pi / float(np.mean(np.diff(times)))
    assert measured == pytest.approx(omega, rel=0.01), (measured, omega)


# ------------------------------------------------------------------------------------ backlash


def test_joint_flies_free_across_the_gear_play(x88: breaker.Boom) -> None:
    """Valves closed, shaft centred in its play, joint given v0: it coasts b / (2 v0), rebounds, crosses b."""
    k, motor = slew(x88)
    play = 0.01  # rad at the joint
    hyd = with_actuator(read_hydraulics(x88.description), k, backlash=play)
    v_start = 0.02
    v0 = np.zeros(x88.nq)
    v0[motor.index] = v_start
    sim = Simulator(x88, dataclasses.replace(QUIET, hold_low_pressure=5e6, gravity=False), q0=x88.neutral(), v0=v0, hydraulics=hyd,
                    control_period=QUIET.physics_step)
    t, v = [0.0], [v_start]
    for _ in range(round(2.5 / QUIET.physics_step)):
        sim.advance()
        t.append(sim.time)
        v.append(float(sim.truth.v[motor.index]))
    tt, vv = np.array(t), np.array(v)
    h = QUIET.physics_step
    # coasting: only the boom's slow centrifugal sway changes the slew's speed (1e-10 per step);
    # on a flank the oil spring changes it by ~1e-4 per step
    first = tt[np.argmax(np.abs(vv - v_start) > 1e-3 * v_start)]
    assert first == pytest.approx(play / (2.0 * v_start), abs=2.5 * h)  # half the play from the centre
    # after the rebound off the oil spring the joint coasts across the whole play at a constant speed
    back = np.flatnonzero(vv < 0.0)
    assert back.size, "no rebound"
    flat = back[np.abs(np.diff(vv[back], prepend=vv[back[0]])) < 1e-5 * v_start]
    runs = np.split(flat, np.flatnonzero(np.diff(flat) != 1) + 1)
    coast = max(runs, key=len)
    speed = abs(float(vv[coast[len(coast) // 2]]))
    duration = tt[coast[-1]] - tt[coast[0]]
    assert duration == pytest.approx(play / speed, abs=2.5 * h)


def test_backlash_on_a_cylinder_is_rejected(x88: breaker.Boom) -> None:
    xml = x88.description.xml.replace(
        '<breaker:chambers dead_volume="1.2e-3" leakage="1e-13"/>',
        '<breaker:chambers dead_volume="1.2e-3" leakage="1e-13"/><breaker:backlash angle="0.01"/>',
        1,
    )
    with pytest.raises(ModelError, match="backlash"):
        read_hydraulics(breaker.Boom.from_xml(xml).description)


# ------------------------------------------------------------------------------------ delay


def test_command_delay_shifts_the_spool_trace_by_whole_cycles(x88: breaker.Boom) -> None:
    hyd = read_hydraulics(x88.description)
    rng = np.random.default_rng(3)
    commands = [Command(rng.uniform(-0.5, 0.5, x88.nq), enable=True) for _ in range(30)]

    def trace(delay: float) -> np.ndarray:
        sim = Simulator(x88, QUIET, hydraulics=dataclasses.replace(hyd, command_delay=delay))
        out = []
        for cmd in commands:
            sim.write(cmd)
            sim.advance()
            out.append(np.array(sim.truth.spool))
        return np.array(out)

    base, late = trace(0.0), trace(0.03)
    assert np.array_equal(late[3:], base[:-3])
    assert np.all(late[:3] == 0.0)


# ------------------------------------------------------------------------------------ switches


def test_switched_off_the_physics_leave_the_nominal_simulator(x88: breaker.Boom) -> None:
    """The thesis plant with every real-boom switch off runs bit for bit as its nominal parts."""
    from breaker.runs.thesis_experiment import load_plant

    plant = load_plant("thesis_boom")
    hyd = read_hydraulics(plant.description)
    stripped = dataclasses.replace(
        hyd,
        command_delay=0.0,
        actuators=tuple(
            dataclasses.replace(
                a, hose=None, backlash=0.0,
                valve=dataclasses.replace(a.valve, flow_gain_extend=1.0, flow_gain_retract=1.0, notch_extend=0.0, notch_retract=0.0),
            )
            for a in hyd.actuators
        ),
    )
    off = dataclasses.replace(QUIET, valve_shape=False, hoses=False, backlash=False, command_delay=False)
    rng = np.random.default_rng(5)
    commands = [Command(rng.uniform(-0.6, 0.6, plant.nq), enable=True) for _ in range(20)]
    off = dataclasses.replace(off, counterbalance=False)
    nominal = breaker.Boom.from_xml(re.sub(r"<breaker:counterbalance[^>]*/>", "", plant.description.xml))
    a = Simulator(plant, off)
    b = Simulator(nominal, QUIET, hydraulics=stripped)
    for cmd in commands:
        for sim in (a, b):
            sim.write(cmd)
            sim.advance()
        assert np.array_equal(a.truth.q, b.truth.q) and np.array_equal(a.truth.p1, b.truth.p1)
    assert hyd.command_delay > 0.0 and any(x.hose is not None for x in hyd.actuators)


# ------------------------------------------------------------------------------------ counterbalance

CBV = (
    '<breaker:counterbalance port="{port}" pilot_ratio="{ratio}" crack_pressure="{crack}" '
    'open_pressure_rise="{rise}" flow_coefficient="{k}" time_constant="{tau}"/>'
)


def with_counterbalance(boom: breaker.Boom, actuator: str, **attrs: object) -> breaker.Boom:
    """``boom`` with a counterbalance valve element added to one actuator."""
    values = {"port": "a", "ratio": 4.0, "crack": 1.3e7, "rise": 3.0e6, "k": 2.0e-6, "tau": 0.05, **attrs}
    xml = boom.description.xml
    start = xml.index(f'<breaker:actuator name="{actuator}"')
    end = xml.index("</breaker:actuator>", start)
    return breaker.Boom.from_xml(xml[:end] + CBV.format(**values) + xml[end:])


def lift_index(boom: breaker.Boom) -> int:
    return list(boom.actuator_names).index("lift_cylinder")


def test_counterbalance_opening_follows_pilot_pressure_and_ratio_with_a_first_order_lag(x88: breaker.Boom) -> None:
    """``y* = clamp((p_load + R p_pilot - p_crack) / dp_open, 0, 1)``, reached as ``1 - exp(-t / tau)``."""
    from breaker.plants.sim.circuit import Circuit

    ratio, crack, rise, tau = 4.0, 1.3e7, 3.0e6, 0.05
    boom = with_counterbalance(x88, "lift_cylinder", ratio=ratio, crack=crack, rise=rise, tau=tau)
    k, m = lift_index(boom), len(boom.actuators)
    hyd = read_hydraulics(boom.description)
    circuit = Circuit(boom, hyd, QUIET)
    c = boom.strokes_closed_form(boom.neutral()).tolist()
    h = circuit.h
    for p_load, p_pilot in [(4.0e6, 1.0e6), (4.0e6, 2.5e6), (4.0e6, 3.0e6), (1.0e7, 1.2e6), (4.0e6, 8.0e6)]:
        expected = min(1.0, max(0.0, (p_load + ratio * p_pilot - crack) / rise))
        circuit.cbv_open[k] = 0.0
        p = [2.0e5] * (2 * m)
        p[k], p[m + k] = p_load, p_pilot
        for n in range(1, 41):
            circuit.forces([0.0] * m, p, c, [0.0] * m, c)
            assert circuit.cbv_open[k] == pytest.approx(expected * (1.0 - math.exp(-n * h / tau)), rel=1e-12, abs=1e-15)
        pilot_to_open = (crack - p_load) / ratio
        assert (expected > 0.0) == (p_pilot > pilot_to_open)


def test_counterbalance_valve_is_an_orifice_in_series_with_the_meter_out_edge(x88: breaker.Boom) -> None:
    """Lowering out of port A: ``Q = K_m K_c y / sqrt(K_m^2 + (K_c y)^2) sqrt(p_A - p_T)`` (Merritt)."""
    from breaker.plants.sim.circuit import Circuit

    kc, rise = 2.0e-6, 3.0e6
    boom = with_counterbalance(x88, "lift_cylinder", k=kc, rise=rise, ratio=4.0, crack=1.3e7)
    k, m = lift_index(boom), len(boom.actuators)
    hyd = read_hydraulics(boom.description)
    valve = hyd.actuators[k].valve
    spool = -0.6
    k_main = valve.flow_coefficient * -valve.opening(spool)
    c = boom.strokes_closed_form(boom.neutral()).tolist()
    p_load = 1.0e7  # 98 bar over the tank: the orifice law's smoothing below 1 bar is 3e-5 of it
    for p_pilot, y in [(1.0e7, 1.0), (1.0e6, (p_load + 4.0 * 1.0e6 - 1.3e7) / rise)]:
        circuit = Circuit(boom, hyd, dataclasses.replace(QUIET, valve_shape=False))
        circuit.cbv_open[k] = y  # held: the target equals it
        p = [2.0e5] * (2 * m)
        p[k], p[m + k] = p_load, p_pilot
        x = [0.0] * m
        x[k] = spool
        circuit.forces(x, p, c, [0.0] * m, c)
        assert circuit.cbv_open[k] == pytest.approx(y, rel=1e-12)
        flow_out = -circuit._da[k] / (circuit.h * circuit._ga[k])  # the A chamber's net flow, at rest
        k_series = k_main * kc * y / math.sqrt(k_main**2 + (kc * y) ** 2)
        assert flow_out == pytest.approx(k_series * math.sqrt(p_load - hyd.tank_pressure), rel=1e-4)


def test_counterbalance_valve_holds_the_load_its_pilot_cannot_open(x88: breaker.Boom) -> None:
    """Crack above ``(1 + R) p_relief`` (no chamber exceeds the relief): commanded down, the lift
    moves only by the compression of its trapped piston-side oil, ``dc <= V_A (p_relief - p_0) / (B A_1)``;
    switched off, it lowers far further."""
    hyd = read_hydraulics(x88.description)
    k = lift_index(x88)
    crack = (1.0 + 1.5) * hyd.relief_pressure + 2.0 * 3.0e6
    boom = with_counterbalance(x88, "lift_cylinder", ratio=1.5, crack=crack)
    u = np.zeros(x88.nq)
    u[k] = -0.6  # retract: lower the boom
    moved = {}
    for on in (True, False):
        sim = Simulator(boom, dataclasses.replace(QUIET, counterbalance=on))
        c0, p0 = float(sim.truth.strokes[k]), float(sim.truth.p1[k])
        v_a = float(sim.chamber_volumes()[0][k])
        for _ in range(100):
            sim.write(Command(u, enable=True))
            sim.advance()
        moved[on] = abs(float(sim.truth.strokes[k]) - c0)
        assert max(sim.circuit.cbv_open) == 0.0
    squeeze = v_a * (hyd.relief_pressure - p0) / (hyd.bulk_modulus * boom.actuators[k].area_1)
    assert moved[True] < squeeze < 5.0 * squeeze < moved[False]


def test_counterbalance_on_a_motor_or_with_a_bad_port_is_rejected(x88: breaker.Boom) -> None:
    from breaker.plants.sim.counterbalance import read_counterbalance

    with pytest.raises(ModelError, match="cylinders only"):
        read_counterbalance(with_counterbalance(x88, "slew_motor"))
    with pytest.raises(ModelError, match="port must be"):
        read_counterbalance(with_counterbalance(x88, "lift_cylinder", port="c"))
    with pytest.raises(ModelError, match="time_constant"):
        read_counterbalance(with_counterbalance(x88, "lift_cylinder", tau=0.0))
    assert read_counterbalance(x88) == [None] * len(x88.actuators)
