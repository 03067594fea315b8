"""``breaker commission`` against the truth of the plants it runs on.

The plants are perturbed copies of the reference boom drawn from the wide envelope
(``campaigns/wide.toml``: overlaps +-0.10, masses +-30 %, pressure sensor offsets, delay); the
truth is the perturbed plant's own URDF and the drawn sensor offsets, never the nominal model.
The valve law's fit and the two-edge orifice law are checked against closed forms.
"""

from __future__ import annotations

import functools
import math
import re
from pathlib import Path

import numpy as np
import pytest

import breaker
from breaker.errors import CommissioningError, ImplausibleValue, InvalidParameter, UnsafeStartPose
from breaker.model import Boom
from breaker.plants.sim import SimConfig, Simulator
from breaker.runs.campaign import SensorModel, draw_run, make_tasks
from breaker.runs.commission import (
    CommissionResult,
    CommissionSettings,
    check_start_pose,
    commission,
    commission_simulated,
    start_pose,
)
from breaker.runs.commission_report import calibrated_urdf, report_data, valves_urdf
from breaker.runs.commission_valve import edge_flow, fit_valve_law
from breaker.runs.envelope import Drawer, load_spec, run_rng
from breaker.runs.perturb import perturb_urdf

WIDE = Path(__file__).resolve().parents[1] / "campaigns" / "wide.toml"
#: Tolerances against the plant's truth.
OVERLAP_TOL = 0.01  # fraction of spool travel
FLOW_TOL = 0.06  # relative
FORCE_TOL = 0.01  # of the largest holding force, over the postures the excitation visits


@functools.cache
def nominal() -> Boom:
    return breaker.load_boom("x88_540r")


@functools.cache
def site():  # type: ignore[no-untyped-def]
    from breaker.cli.run import boom_and_site

    return boom_and_site("x88_540r", None)[1]


@functools.cache
def drawn_run(index: int):  # type: ignore[no-untyped-def]
    """A run of a wide campaign (seed 0): plant, sensors; commissioned through those sensors."""
    env = load_spec(str(WIDE))
    task = make_tasks(nominal().description.xml, site(), env, [23], 40, 0, indices=[index])[0]
    drawn = draw_run(task, nominal())
    plant = Boom.from_xml(drawn.plant_xml)
    s = drawn.sensors
    result = commission_simulated(
        nominal(), plant, site().grid_top_z_m, drawn.sim_config, SensorModel(s.p1_offset, s.p2_offset, s.delay_cycles), seed=1,
    )
    return drawn, plant, result


# runs 0 and 5 of the wide campaign perturb the reference boom itself (not the thesis plant,
# whose notched valves have no single "true" overlap)
RUNS = [0, 5]


@pytest.mark.parametrize("index", RUNS)
def test_valve_overlaps_and_flow_gains_match_the_plant(index: int) -> None:
    drawn, plant, result = drawn_run(index)
    assert drawn.values["plant.base"] == 0.0
    moved = 0
    for m in result.valves:
        v = plant.hydraulics.actuator(m.actuator).valve
        ext = m.direction == "extend"
        true_overlap = v.overlap_extend if ext else v.overlap_retract
        true_flow = v.nominal_flow * (v.flow_gain_extend if ext else v.flow_gain_retract)
        nominal_overlap = nominal().hydraulics.actuator(m.actuator).valve.overlap_extend if ext else (
            nominal().hydraulics.actuator(m.actuator).valve.overlap_retract)
        assert abs(m.overlap - true_overlap) <= OVERLAP_TOL, (m.actuator, m.direction, m.overlap, true_overlap)
        assert abs(m.flow / true_flow - 1.0) <= FLOW_TOL, (m.actuator, m.direction, m.flow, true_flow)
        moved += abs(true_overlap - nominal_overlap) > 2 * OVERLAP_TOL
    assert moved >= 3  # the plant really differs from the nominal: the test can fail


@pytest.mark.parametrize("index", RUNS)
def test_the_effective_bulk_modulus_matches_the_plant(index: int) -> None:
    """Through the drawn sensors (offsets, noise, 14-18 bit encoders, delay): the plant's oil."""
    _, plant, result = drawn_run(index)
    assert result.stiffness is not None and result.stiffness.identified
    assert result.stiffness.modulus == pytest.approx(plant.hydraulics.bulk_modulus, rel=0.04)
    assert Boom.from_xml(calibrated_urdf(result)).hydraulics.bulk_modulus == pytest.approx(result.stiffness.modulus, rel=1e-5)


@pytest.mark.parametrize("index", RUNS)
def test_gravity_and_sensor_offsets_give_the_measured_holding_forces(index: int) -> None:
    """What the force estimate sees: pressures (with their offsets) against the model's gravity."""
    drawn, plant, result = drawn_run(index)
    boom = nominal()
    s = drawn.sensors
    f0_true = s.p1_offset * boom.area_1 - s.p2_offset * boom.area_2
    calibrated = Boom.from_xml(calibrated_urdf(result))
    from breaker.runs.commission import _excitation

    traj = _excitation(boom.description.xml, CommissionSettings())
    err_cal, err_nom, peak = np.zeros(boom.nq), np.zeros(boom.nq), np.zeros(boom.nq)
    for q in traj.position(np.linspace(0.0, traj.period, 100)):
        jc_t = boom.state(q).J_c.T
        measured = np.linalg.solve(jc_t, plant.gravity(q)) + f0_true
        peak = np.maximum(peak, np.abs(measured))
        err_cal = np.maximum(err_cal, np.abs(np.linalg.solve(jc_t, calibrated.gravity(q)) + result.force_offset - measured))
        err_nom = np.maximum(err_nom, np.abs(np.linalg.solve(jc_t, boom.gravity(q)) - measured))
    loaded = peak > 1000.0  # the cylinders carrying the boom (the slew motor carries no gravity)
    assert np.all(err_cal[loaded] <= FORCE_TOL * peak[loaded]), err_cal / peak
    assert np.any(err_nom[loaded] > 5 * FORCE_TOL * peak[loaded])  # the nominal model is far off


def test_the_calibrated_urdf_changes_only_what_was_measured() -> None:
    _, _, result = drawn_run(0)
    text = calibrated_urdf(result)
    old = nominal().description.xml
    assert re.findall(r"<!--.*?-->", text, flags=re.S) == re.findall(r"<!--.*?-->", old, flags=re.S)
    def attrs(xml: str, tag: str) -> list[dict[str, str]]:
        return [dict(re.findall(r'(\w+)="([^"]*)"', t)) for t in re.findall(rf"<{tag}\b[^>]*>", xml, flags=re.S)]

    for tag in ("breaker:stroke", "breaker:bore", "breaker:eye", "limit", "breaker:position_control",
                "breaker:chambers", "joint", "axis"):
        assert attrs(text, tag) == attrs(old, tag), tag
    new_h, old_h = attrs(text, "breaker:hydraulics")[0], attrs(old, "breaker:hydraulics")[0]
    assert result.stiffness is not None and result.stiffness.identified
    assert float(new_h.pop("bulk_modulus")) == pytest.approx(result.stiffness.modulus, rel=1e-5)
    old_h.pop("bulk_modulus")
    assert new_h == old_h
    cal = Boom.from_xml(text)
    for m in result.valves:
        v = cal.hydraulics.actuator(m.actuator).valve
        got = v.overlap_extend if m.direction == "extend" else v.overlap_retract
        assert got == pytest.approx(m.overlap, abs=1e-5)
        flow = v.nominal_flow * (v.flow_gain_extend if m.direction == "extend" else v.flow_gain_retract)
        assert flow == pytest.approx(m.flow, rel=1e-5)
    data = report_data(result)
    assert {"overlap", "overlap_std", "overlap_nominal", "flow_m3_s", "flow_std_m3_s", "flow_nominal_m3_s"} <= set(data["valves"][0])


def test_valves_urdf_writes_both_sides_into_the_valve_element_only() -> None:
    from breaker.runs.commission_valve import ValveMeasurement

    def m(side: str, overlap: float, flow: float) -> ValveMeasurement:
        return ValveMeasurement("lift_cylinder", side, overlap, overlap, 0.0, flow, 0.0, (), (), (), 0.0)

    old = nominal().description.xml
    text = valves_urdf(old, (m("extend", 0.31, 2.0e-3), m("retract", 0.12, 0.5e-3)))
    v = Boom.from_xml(text).hydraulics.actuator("lift_cylinder").valve
    assert (v.overlap_extend, v.overlap_retract) == (pytest.approx(0.31), pytest.approx(0.12))
    assert v.nominal_flow == pytest.approx(math.sqrt(2.0e-3 * 0.5e-3), rel=1e-5)
    assert v.nominal_flow * v.flow_gain_extend == pytest.approx(2.0e-3, rel=1e-5)
    assert v.nominal_flow * v.flow_gain_retract == pytest.approx(0.5e-3, rel=1e-5)
    other = Boom.from_xml(text).hydraulics.actuator("tilt_cylinder").valve
    assert other == nominal().hydraulics.actuator("tilt_cylinder").valve
    assert len(text.splitlines()) == len(old.splitlines())


def test_the_valve_law_fit_recovers_a_known_line() -> None:
    u0, qn = 0.23, 1.7e-3
    u = np.array([0.25, 0.28, 0.31, 0.36, 0.42])
    z = qn * (u - u0) / (1.0 - u0)
    got = fit_valve_law(u, z)
    assert got[0] == pytest.approx(u0, abs=1e-12) and got[2] == pytest.approx(qn, rel=1e-12)
    assert got[1] < 1e-9 and got[3] < 1e-12
    with pytest.raises(CommissioningError, match="does not grow"):
        fit_valve_law(u, -z)


def test_edge_flow_inverts_the_two_orifice_equations() -> None:
    """Both edges pass A v through K_v x sqrt(dp): from the pressures they set, K_v x back."""
    kvx, a_in, a_out, ps, pt, v = 3.0e-7, 0.0254, 0.0159, 21.0e6, 2.0e5, 0.02
    dp_in, dp_out = (a_in * v / kvx) ** 2, (a_out * v / kvx) ** 2
    settings = CommissionSettings()
    got = edge_flow(np.array([v]), a_in, a_out, np.array([ps - dp_in]), np.array([pt + dp_out]), np.array([ps]), pt, settings)
    assert got[0] == pytest.approx(kvx, rel=1e-12)
    # a cavitating fed chamber: the meter-out edge alone
    got = edge_flow(np.array([v]), a_in, a_out, np.array([pt]), np.array([pt + dp_out]), np.array([ps]), pt, settings)
    assert got[0] == pytest.approx(kvx, rel=1e-12)


def test_an_unsafe_start_pose_is_refused_naming_the_limit() -> None:
    boom = nominal()
    rest = np.asarray(site().rest_q, float)  # the folded transport pose: cylinders near their ends
    with pytest.raises(UnsafeStartPose) as info:
        check_start_pose(boom, rest, CommissionSettings(), site().grid_top_z_m)
    err = info.value
    assert not err.lower <= err.value <= err.upper
    assert err.name in boom.actuator_names or err.name in boom.joint_names
    check_start_pose(boom, start_pose(boom), CommissionSettings(), site().grid_top_z_m)  # the default is safe


def _plant(offset: float) -> Boom:
    xml = nominal().description.xml
    return Boom.from_xml(re.sub(
        r'(<breaker:actuator name="lift_cylinder".*?overlap_extend=")([^"]+)"',
        lambda mm: f'{mm.group(1)}{float(mm.group(2)) + offset}"', xml, count=1, flags=re.S,
    ))


def test_a_value_out_of_its_plausible_band_is_refused_with_the_bound() -> None:
    settings = CommissionSettings(overlap_band=0.04)
    plant = _plant(0.08)  # lift overlap 0.28 against a nominal 0.20
    with pytest.raises(ImplausibleValue) as info:
        commission_simulated(nominal(), plant, site().grid_top_z_m, settings=settings)
    err = info.value
    assert err.name == "lift_cylinder overlap_extend"
    assert err.value == pytest.approx(0.28, abs=OVERLAP_TOL)
    assert (err.lower, err.upper) == (pytest.approx(0.16), pytest.approx(0.24))


def test_a_step_leaving_its_bounds_stops_with_the_valves_neutral() -> None:
    # a budget too small for three steps: the planner stops each before it, then the test refuses
    settings = CommissionSettings(max_excursion=0.002)
    sim = Simulator(nominal(), SimConfig(grid_top_z=site().grid_top_z_m), q0=start_pose(nominal()))
    with sim:
        with pytest.raises(CommissioningError, match="travel budget") as info:
            commission(sim, nominal(), site().grid_top_z_m, settings)
        assert info.value.step.startswith("valve ")
        assert not np.any(sim.last_command.spool) and not sim.last_command.enable
        for _ in range(200):  # valves neutral: the boom comes to rest and stays
            sim.advance()
        q1 = sim.truth.q.copy()
        for _ in range(100):
            sim.advance()
        assert np.max(np.abs(sim.truth.q - q1)) < 1e-3


def test_settings_are_validated() -> None:
    with pytest.raises(InvalidParameter, match="step_offsets"):
        CommissionSettings(step_offsets=(0.01, 0.02))
    with pytest.raises(InvalidParameter, match="measure_s"):
        CommissionSettings(step_s=0.5, measure_s=0.5)
    with pytest.raises(InvalidParameter, match="ramp_max"):
        CommissionSettings(ramp_max=1.0)


def test_the_result_offers_a_sensor_correction() -> None:
    _, _, result = drawn_run(0)
    assert isinstance(result, CommissionResult)
    corr = result.sensor_correction()
    f = corr.p1_offset * nominal().area_1 - corr.p2_offset * nominal().area_2
    assert np.allclose(f, result.force_offset)


def test_drawer_of_the_wide_envelope_draws_wider_than_the_default() -> None:
    wide = load_spec(str(WIDE))
    default = load_spec(None)
    assert wide.range("plant.overlap_offset") == (-0.10, 0.10)
    assert wide.range("plant.link_mass_scale") == (0.7, 1.3) and wide.range("plant.hammer_mass_scale") == (0.7, 1.3)
    assert default.range("plant.overlap_offset") == (-0.05, 0.05)
    d = Drawer(wide, run_rng(0, 0))
    assert Boom.from_xml(perturb_urdf(nominal().description.xml, d)).nq == nominal().nq


@functools.cache
def thesis_slew_tests() -> tuple[Boom, tuple]:  # type: ignore[type-arg]
    """Both slew valve tests on the thesis plant (a fast, heavy slew on soft hoses whose speed
    oscillates at the 0.7 s oil-column period), driven from the nominal model's start pose."""
    from breaker.runs.commission import first_side
    from breaker.runs.commission_steps import Driver, Guard
    from breaker.runs.commission_valve import valve_test

    plant = Boom.from_xml((Path(breaker.__file__).resolve().parents[1] / "urdf" / "plants" / "thesis_boom.urdf").read_text())
    settings = CommissionSettings()
    sim = Simulator(plant, SimConfig(grid_top_z=site().grid_top_z_m), q0=start_pose(nominal()), seed=1)
    with sim:
        drv = Driver(sim, Guard(nominal(), settings, site().grid_top_z_m), nominal())
        side = first_side(nominal(), np.asarray(drv.sample.q, float), 0, settings)
        return plant, tuple(valve_test(drv, 0, sign, settings) for sign in (side, -side))


def test_the_thesis_slew_is_measured_within_its_travel_budget_counted_in_joint_angle() -> None:
    plant, tests = thesis_slew_tests()
    budget = CommissionSettings().max_excursion * (nominal().q_upper[0] - nominal().q_lower[0])  # rad of the slew
    v = plant.hydraulics.actuator("slew_motor").valve
    for m in tests:
        assert m.excursion <= budget  # joint angle, not the shaft's (100 times more)
        assert len(m.spool) >= 3
    # the fast side's steps did not fit one budget: its test drove back to make room (the slow
    # side of the thesis slew, flow gain 1.3 since the reading of issue 19, fits without)
    assert any(m.returns >= 1 for m in tests), [(m.direction, m.returns) for m in tests]
    retract = next(m for m in tests if m.direction == "retract")
    assert abs(retract.overlap - v.overlap_retract) <= OVERLAP_TOL  # the side without a notch


def test_a_real_overrun_still_aborts_with_the_valves_neutral() -> None:
    """A plan that fails (the joint keeps going after the spool is neutral: here a budget
    smaller than the motion the ramp needs to see the joint move) is an abort, not a fit."""
    settings = CommissionSettings(max_excursion=0.0003)
    plant = Boom.from_xml((Path(breaker.__file__).resolve().parents[1] / "urdf" / "plants" / "thesis_boom.urdf").read_text())
    sim = Simulator(plant, SimConfig(grid_top_z=site().grid_top_z_m), q0=start_pose(nominal()))
    with sim:
        with pytest.raises(CommissioningError, match=r"slew_motor travelled .* rad of its joint"):
            commission(sim, nominal(), site().grid_top_z_m, settings)
        assert not np.any(sim.last_command.spool)
