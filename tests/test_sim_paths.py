"""The fast (scalar, armature) and the general (matrix) integrators agree.

Both call the same circuit kernel; what differs is the multibody solve (ABA with the implicit
term as joint armature and Sherman-Morrison for contacts, against CRBA and a dense solve) and
the stroke kinematics, so they must agree to rounding over random states and commands.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

import breaker
from breaker.errors import PlantFault
from breaker.plants.sim import Rock, SimConfig, Simulator
from breaker.signals import Command

unit = st.floats(0.0, 1.0)
sym = st.floats(-1.0, 1.0)


@st.composite
def scenarios(draw: st.DrawFn) -> dict[str, object]:
    return {
        "q": draw(st.lists(st.floats(0.1, 0.9), min_size=6, max_size=6)),  # cut to the joints
        "v": draw(st.lists(sym, min_size=6, max_size=6)),
        "p": draw(st.lists(st.floats(0.2e6, 18e6), min_size=14, max_size=14)),  # up to 7 actuators
        "spool": draw(st.lists(sym, min_size=7, max_size=7)),
        "spool2": draw(st.lists(sym, min_size=7, max_size=7)),
        "hammer": draw(st.booleans()),
        "force": draw(st.lists(st.floats(-2e4, 2e4), min_size=3, max_size=3)),
        "rock_depth": draw(st.one_of(st.none(), st.floats(0.0005, 0.02))),
    }


def run(boom: breaker.Boom, sc: dict[str, object], fast: bool) -> tuple[np.ndarray, ...]:
    m = len(boom.actuators)
    q = boom.q_lower + np.asarray(sc["q"])[: boom.nq] * (boom.q_upper - boom.q_lower)
    v = 0.05 * np.asarray(sc["v"])[: boom.nq]
    p = np.asarray(sc["p"])
    rocks = []
    if sc["rock_depth"] is not None:
        x, y, z = boom.tool_position(q)
        rocks = [Rock(float(x), float(y), float(z) - float(sc["rock_depth"]), break_time=1e9)]  # type: ignore[arg-type]
    sim = Simulator(
        boom, SimConfig(ideal_sensors=True, fast_path=fast), rocks=rocks, q0=q, v0=v,
        initial_pressures=(p[:m], p[7 : 7 + m]),
    )
    sim.set_tool_force(np.asarray(sc["force"]))
    sim.write(Command(np.asarray(sc["spool"])[:m], hammer_on=bool(sc["hammer"]), enable=True))
    for i in range(16):
        if i == 8:
            sim.write(Command(np.asarray(sc["spool2"])[:m], hammer_on=bool(sc["hammer"]), enable=True))
        sim.advance()
    t = sim.truth
    return t.q, t.v, np.concatenate([t.p1, t.p2]), t.spool, t.tool_force


# found by hypothesis: chambers at 2 bar, the boom falling onto its oil; a step that changed a
# chamber by its whole volume took the logarithm of a negative number (math domain error)
_FALLING = {"q": [0.5, 0.109375, 0.25, 0.84375, 0.5, 0.5], "v": [0.0] * 6, "p": [2.0e5] * 14, "spool": [0.0] * 7,
            "spool2": [0.0] * 7, "hammer": False, "force": [0.0, 0.0, 0.0], "rock_depth": None}


# found by hypothesis: ql_twin at 2 bar with its breaker joint high and the tilt low starts with the
# tool 1.28 m inside the grid; the grid's spring throws the hammer through its cylinder's end stop to
# where its H-link cannot close (analysed in test_a_falling_boom_stays_inside_its_end_stops)
_THROUGH_THE_STOP = {**_FALLING, "q": [0.5, 0.109375, 0.125, 0.75, 0.5, 0.5]}


def run_or_fault(boom: breaker.Boom, sc: dict[str, object], fast: bool) -> tuple[np.ndarray, ...] | str:
    """:func:`run`'s state, or the message of the PlantFault the simulator stopped with."""
    try:
        return run(boom, sc, fast=fast)
    except PlantFault as err:
        return str(err)


@settings(max_examples=30)
@given(sc=scenarios())
@example(sc=_FALLING)
@example(sc=_THROUGH_THE_STOP)
def test_fast_and_general_paths_agree(boom: breaker.Boom, sc: dict[str, object]) -> None:
    fast = run_or_fault(boom, sc, fast=True)
    general = run_or_fault(boom, sc, fast=False)
    if isinstance(fast, str) or isinstance(general, str):  # a fault: both paths, the same one
        assert fast == general
        return
    assert_paths_agree(fast, general)
    # the tool force: a rock's 3e7 N/m turns the 1 um bound into 30 N
    np.testing.assert_allclose(fast[4], general[4], rtol=0, atol=30.0)


def assert_paths_agree(fast: tuple[np.ndarray, ...], general: tuple[np.ndarray, ...]) -> None:
    """The integrators solve the same dynamics two ways (armature + Sherman-Morrison against CRBA
    + solve); rounding, amplified by the stiff oil columns over 16 cycles, reached 1.5e-9 rad and
    2.4e-7 of a pressure over random draws. The bounds sit far below any physical effect and far
    above rounding: 1e-7 rad is 1 um at a 10 m reach, 1e-6 of 200 bar is 20 Pa."""
    q_f, v_f, p_f, x_f, *_ = fast
    q_g, v_g, p_g, x_g, *_ = general
    np.testing.assert_array_equal(x_f, x_g)  # the spools see no state: identical
    np.testing.assert_allclose(q_f, q_g, rtol=0, atol=1e-7)
    # rounding grows with the speed: a boom falling onto its oil at 4.7 rad/s differed by 1.3e-6
    np.testing.assert_allclose(v_f, v_g, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(p_f, p_g, rtol=1e-6, atol=20.0)


@settings(max_examples=10)
@given(sc=scenarios())
def test_fast_and_general_paths_agree_with_the_real_boom_physics_on(sc: dict[str, object]) -> None:
    """The thesis plant: notched valves, per-direction gains, hoses, slew backlash, command delay."""
    from breaker.runs.thesis_experiment import load_plant

    boom = load_plant("thesis_boom")
    assert_paths_agree(run(boom, sc, fast=True), run(boom, sc, fast=False))


def test_a_falling_boom_stays_inside_its_end_stops() -> None:
    """ql_twin at 2 bar onto its oil (valves shut) stays inside its end stops.

    Analysed (review B11; was a strict xfail "passes its end stop ... not yet analysed"): the
    hypothesis draw starts the tool 1.28 m *inside* the grid (its top at z = 0), so the grid's
    contact spring, not the fall, threw the hammer at 72 rad/s within one cycle (the same at
    5 us steps and at 50 bar: neither the integrator nor the oil) through the breaker cylinder's
    end stop (0.82 m) and past its H-link's toggle (the stroke's minimum, 0.778 m at -3.92 rad,
    4 cm of stroke beyond the stop), where a stroke-space stop turns the joint further and the
    link leaves its closing range. The end stop is not at fault; with the grid out of reach the
    boom settles on its oil within millimetres. Left for the simulator's owner: refusing (or
    naming) an initial state inside the grid.
    """
    boom = breaker.load_boom("ql_twin")
    m = len(boom.actuators)
    q0 = boom.q_lower + np.asarray(_THROUGH_THE_STOP["q"])[: boom.nq] * (boom.q_upper - boom.q_lower)
    assert boom.tool_position(q0)[2] < SimConfig().grid_top_z - 1.0  # the draw's start: inside the grid
    tank = np.full(m, 2.0e5)
    sim = Simulator(boom, SimConfig(ideal_sensors=True, grid_top_z=-50.0), q0=q0, v0=np.zeros(boom.nq), initial_pressures=(tank, tank))
    qs = []
    with sim:
        sim.write(Command(np.zeros(m), enable=True))
        for _ in range(16):
            sim.advance()
            qs.append(np.array(sim.truth.q))
    q = np.array(qs)
    lower = boom.model.lowerPositionLimit
    assert np.all(q >= lower - 0.1)  # an end stop just past the joint limit holds the fall
    assert np.max(np.abs(q - q0)) < 0.02  # shut valves: it sinks onto its oil, it does not fall



@pytest.mark.parametrize("name", ["ql_twin", "x88_540r"])
def test_compiled_period_end_is_the_thermal_model_on_the_model_stroke_map(name: str) -> None:
    """The simulator's compiled end of a control period (``step_kernels.period_end``) feeds the
    oil's heat balance exactly (bitwise) what ``OilThermal.advance`` computes from the model's own
    stroke map (``Boom.strokes_and_jacobian``, the eye frames' linkage code on ql_twin's four-bar)
    and the chamber pressures, period after period of a moving run with the hammer on and off."""
    from breaker.plants.sim.thermal import OilThermal

    boom = breaker.load_boom(name)
    sim = Simulator(boom, seed=2)
    assert sim._end is not None  # the compiled end runs on this boom
    ref = OilThermal(boom, sim.hydraulics)
    m = len(boom.actuators)
    rng = np.random.default_rng(4)
    amp, w = rng.uniform(-0.7, 0.7, m), rng.uniform(1.0, 4.0, m)
    moved = 0.0
    for k in range(120):
        hammer = (k // 30) % 2 == 1
        sim.write(Command(amp * np.sin(w * k * sim.control_period), hammer_on=hammer, enable=True))
        ref.temperature = sim.thermal.temperature
        sim.advance()
        s = sim._state
        rates = boom.strokes_and_jacobian(s.q)[1] @ s.v
        moved += float(np.abs(rates).sum())
        ref.advance(sim.control_period, s.p, rates, hammer, *sim.circuit.pump)
        assert (ref.losses, ref.supply_pressure, ref.temperature) == (
            sim.thermal.losses, sim.thermal.supply_pressure, sim.thermal.temperature
        )
    assert moved > 0.1  # the pistons moved: the piston power was not zero
