"""The thesis' measured experiment reproduced on the reconstructed plant (urdf/plants/thesis_boom.urdf).

References: the thesis' own figures (Hulttinen 2017, sec. 4.2 and 5: maximum Cartesian error
17 cm, static error on Y about 3 cm, approach overshoots up to 10 cm; lag on positive slew
openings; velocity feedforward slightly worse than P) within 30 %, and its measured lowest
hydraulic natural frequency (8.976 rad/s) against the closed form of the plant's URDF values.
Its slew against the thesis' words: the valve signal oscillating around zero (Fig. 4.6) during
the moves, smoothed by feedforward (sec. 4.2), while at rest the valve is shut with a static
error (the URDF's overlaps: at rest the spool sits between the compensated and the real
positive edge, the error positive since the overcompensated negative side cannot hold one).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

import breaker
from breaker.cli import main
from breaker.kinematics import VERTICAL_PITCH, ClosedFormIK
from breaker.model import Boom, RotaryMotor, default_site
from breaker.model.hydraulics import read_hydraulics
from breaker.runs.thesis_experiment import (
    THESIS_FIGURES,
    ThesisRun,
    load_plant,
    run_thesis_experiment,
)
from breaker.runs.thesis_plots import write_thesis_plots

TARGETS = (11, 35)


@pytest.fixture(scope="module")
def runs() -> dict[tuple[int, bool], ThesisRun]:
    model = breaker.load_boom("x88_540r")
    plant = load_plant("thesis_boom")
    site = default_site("x88_540r")
    return {
        (t, ff): run_thesis_experiment(model, plant, site, t, feedforward=ff) for t in TARGETS for ff in (False, True)
    }


def within(value: float, reference: float, rel: float = 0.3) -> bool:
    return abs(value - reference) <= rel * reference


def test_filtered_p_reproduces_the_thesis_dynamic_and_static_accuracy(runs: dict[tuple[int, bool], ThesisRun]) -> None:
    """17 cm at both targets; 3 cm on Y at 35 (Fig. 4.7), the largest static error (sec. 5)."""
    for target in TARGETS:
        f = runs[(target, False)].figures
        assert within(f["max_cartesian_error_m"], THESIS_FIGURES["max_cartesian_error_m"]), f
    assert within(runs[(35, False)].figures["static_error_y_m"], THESIS_FIGURES["static_error_y_m"])
    worst = max(runs[(t, False)].figures["static_error_m"] for t in TARGETS)
    assert within(worst, THESIS_FIGURES["static_error_y_m"]), worst


@pytest.mark.parametrize("feedforward", [False, True])
@pytest.mark.parametrize("target", TARGETS)
def test_tool_runs_the_thesis_overshoot_below_its_reference_on_z(
    runs: dict[tuple[int, bool], ThesisRun], target: int, feedforward: bool
) -> None:
    """Up to 10 cm below the reference on Z over the approach and return, with and without feedforward."""
    f = runs[(target, feedforward)].figures
    assert within(f["approach_overshoot_m"], THESIS_FIGURES["approach_overshoot_m"]), f
    if not feedforward:
        assert f["approach_lead_m"] < 0.3 * f["approach_overshoot_m"]  # P: lagging below on the way up


@pytest.mark.parametrize("target", TARGETS)
def test_slew_lags_more_on_positive_openings(runs: dict[tuple[int, bool], ThesisRun], target: int) -> None:
    f = runs[(target, False)].figures
    assert f["slew_lag_positive_rad"] > 1.15 * f["slew_lag_negative_rad"], f


@pytest.mark.parametrize("target", TARGETS)
def test_feedforward_is_no_better_than_p(runs: dict[tuple[int, bool], ThesisRun], target: int) -> None:
    """Thesis: "a slightly negative effect on the dynamic accuracy"."""
    p = runs[(target, False)].figures["max_cartesian_error_m"]
    ff = runs[(target, True)].figures["max_cartesian_error_m"]
    assert p <= ff <= 1.3 * THESIS_FIGURES["max_cartesian_error_m"], (p, ff)


@pytest.mark.parametrize("target", TARGETS)
def test_slew_valve_oscillates_around_zero_while_moving_and_feedforward_smoothens_it(
    runs: dict[tuple[int, bool], ThesisRun], target: int
) -> None:
    """Fig. 4.6 and sec. 4.2: more sign changes than the two moves' own two, fewer with feedforward."""
    p, ff = runs[(target, False)], runs[(target, True)]
    moving_s = sum(g.path.duration for g in p.legs if g.name in ("travel", "back"))
    assert p.figures["slew_moving_reversals_per_s"] * moving_s >= 3, p.figures
    assert ff.figures["slew_moving_reversals_per_s"] < p.figures["slew_moving_reversals_per_s"]


def test_the_oscillation_is_the_overcompensated_negative_overlap() -> None:
    """With the plant's negative overlap set to the model's (no relay), one sign change per move at most."""
    model = breaker.load_boom("x88_540r")
    xml = load_plant("thesis_boom").description.xml.replace('overlap_retract="0.172"', 'overlap_retract="0.18"')
    assert 'overlap_retract="0.18"' in xml
    plant = Boom.from_xml(xml)
    run = run_thesis_experiment(model, plant, default_site("x88_540r"), 35)
    moving_s = sum(g.path.duration for g in run.legs if g.name in ("travel", "back"))
    assert run.figures["slew_moving_reversals_per_s"] * moving_s <= 2


@pytest.mark.parametrize("target", TARGETS)
def test_at_rest_the_slew_valve_is_shut_on_its_positive_side(runs: dict[tuple[int, bool], ThesisRun], target: int) -> None:
    """No hunting; at each rest's end the spool between the compensated edge (the model's
    overlap) and the real one plus its notch, with the error positive (any negative error opens
    the overcompensated negative side)."""
    model = breaker.load_boom("x88_540r")
    v_model = model.hydraulics.actuators[0].valve
    v_plant = read_hydraulics(load_plant("thesis_boom").description).actuators[0].valve
    assert v_model.overlap_retract > v_plant.overlap_retract and v_model.overlap_extend < v_plant.overlap_extend
    for feedforward in (False, True):
        run = runs[(target, feedforward)]
        assert run.figures["slew_rest_reversals_per_s"] == 0.0
        for leg in run.legs:
            if not leg.name.startswith("rest"):
                continue
            k = int(np.searchsorted(run.time, leg.path.t_end - 1e-9)) - 1
            assert run.q_ref[k, 0] - run.q[k, 0] > 0.0, leg.name
            assert v_model.overlap_extend <= run.spool[k, 0] <= v_plant.overlap_extend + v_plant.notch_extend, leg.name


def test_plant_slew_frequency_is_the_thesis_measured_one() -> None:
    """omega_h^2 = D^2 N^2 (1/C_A + 1/C_B) / J at the thesis' farthest target (31), from the URDF."""
    plant = load_plant("thesis_boom")
    k = next(k for k, a in enumerate(plant.actuators) if isinstance(a, RotaryMotor))
    motor = plant.actuators[k]
    assert isinstance(motor, RotaryMotor)
    hyd = read_hydraulics(plant.description)
    act = hyd.actuators[k]
    assert act.hose is not None
    site = default_site("x88_540r")
    q = ClosedFormIK(plant).solve(site.cell_target(31, site.travel_z_m), VERTICAL_PITCH, 0.0)
    inertia = float(plant.mass_matrix(q)[motor.index, motor.index])
    c_a = (act.chambers.dead_volume_a + act.hose.volume_a) / hyd.bulk_modulus + act.hose.compliance_a
    c_b = (act.chambers.dead_volume_b + act.hose.volume_b) / hyd.bulk_modulus + act.hose.compliance_b
    omega = math.sqrt(motor.displacement_rad**2 * motor.gear_ratio**2 * (1.0 / c_a + 1.0 / c_b) / inertia)
    assert omega == pytest.approx(2.0 * math.pi / 0.7, rel=0.1)


def test_plots_follow_the_thesis_layout(runs: dict[tuple[int, bool], ThesisRun], tmp_path: Path) -> None:
    files = write_thesis_plots(runs[(35, False)], tmp_path)
    assert [f.name for f in files] == ["tracking.png", "cartesian_error.png"]
    assert all(f.stat().st_size > 10_000 for f in files)


def test_cli_names_an_unknown_plant_in_one_line(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["thesis-experiment", "--target", "11", "--plant", "no_such_boom"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no_such_boom" in err[0]


def test_cli_prints_the_table_and_writes_report_and_plots(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    report = tmp_path / "figures.json"
    status = main(["thesis-experiment", "--target", "35", "--feedforward", "--report", str(report), "--plot", str(tmp_path)])
    assert status == 0
    out = capsys.readouterr().out
    assert "thesis_boom" in out and "(thesis)" in out
    data = json.loads(report.read_text())
    assert data["thesis"] == THESIS_FIGURES and data["feedforward"] is True
    assert set(THESIS_FIGURES) <= set(data["simulated"])
    assert (tmp_path / "tracking.png").is_file() and (tmp_path / "cartesian_error.png").is_file()
