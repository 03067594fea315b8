"""The thesis' measured experiment reproduced on the reconstructed plant (urdf/plants/thesis_boom.urdf).

References: the thesis' own figures (Hulttinen 2017, sec. 4.2 and 5: maximum Cartesian error
17 cm, static error on Y about 3 cm, approach overshoots up to 10 cm; lag on positive slew
openings; velocity feedforward slightly worse than P) within 30 %, and its measured lowest
hydraulic natural frequency (8.976 rad/s) against the closed form of the plant's URDF values.
The second reading (urdf/plants/thesis_boom_hunting.urdf) against the thesis' words on the slew:
its valve signal oscillating around zero (Fig. 4.6), the error on Y of about 3 cm (Fig. 4.7),
feedforward smoothing the rotation valve's signal (sec. 4.2).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import pytest

import breaker
from breaker.cli import main
from breaker.kinematics import VERTICAL_PITCH, ClosedFormIK
from breaker.model import RotaryMotor, default_site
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


@pytest.mark.parametrize("target", TARGETS)
def test_filtered_p_reproduces_the_thesis_dynamic_and_static_accuracy(runs: dict[tuple[int, bool], ThesisRun], target: int) -> None:
    f = runs[(target, False)].figures
    assert within(f["max_cartesian_error_m"], THESIS_FIGURES["max_cartesian_error_m"]), f
    assert within(f["static_error_y_m"], THESIS_FIGURES["static_error_y_m"]), f


@pytest.mark.parametrize("target", TARGETS)
def test_approach_overshoot_reaches_the_thesis_figure(runs: dict[tuple[int, bool], ThesisRun], target: int) -> None:
    """Up to 10 cm over the thesis' runs: with feedforward the tool runs ahead, below its reference."""
    worst = max(runs[(target, ff)].figures["approach_overshoot_m"] for ff in (False, True))
    assert within(worst, THESIS_FIGURES["approach_overshoot_m"]), worst
    assert runs[(target, False)].figures["approach_overshoot_m"] < worst  # P alone lags above it


@pytest.mark.parametrize("target", TARGETS)
def test_slew_lags_more_on_positive_openings(runs: dict[tuple[int, bool], ThesisRun], target: int) -> None:
    f = runs[(target, False)].figures
    assert f["slew_lag_positive_rad"] > 1.15 * f["slew_lag_negative_rad"], f


@pytest.mark.parametrize("target", TARGETS)
def test_feedforward_is_no_better_than_p(runs: dict[tuple[int, bool], ThesisRun], target: int) -> None:
    p = runs[(target, False)].figures["max_cartesian_error_m"]
    ff = runs[(target, True)].figures["max_cartesian_error_m"]
    assert ff >= p, (p, ff)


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


# ---------------------------------------------- the hunting reading (urdf/plants/thesis_boom_hunting.urdf)


@pytest.fixture(scope="module")
def hunting() -> dict[tuple[int, bool], ThesisRun]:
    model = breaker.load_boom("x88_540r")
    plant = load_plant("thesis_boom_hunting")
    site = default_site("x88_540r")
    cases = ((11, False), (35, False), (35, True))
    return {(t, ff): run_thesis_experiment(model, plant, site, t, feedforward=ff) for t, ff in cases}


def test_the_fixed_point_reading_keeps_the_slew_valve_shut_at_rest(runs: dict[tuple[int, bool], ThesisRun]) -> None:
    """thesis_boom: the static error is a fixed point inside the uncompensated overlap: no hunting."""
    for target in TARGETS:
        assert runs[(target, False)].figures["slew_rest_reversals_per_s"] < 0.05


@pytest.mark.parametrize("target", TARGETS)
def test_the_hunting_reading_oscillates_around_zero_at_the_thesis_gains(
    hunting: dict[tuple[int, bool], ThesisRun], target: int
) -> None:
    """Thesis Fig. 4.6: "the control signal of the rotation valve is oscillating around zero"."""
    f = hunting[(target, False)].figures
    assert f["slew_rest_reversals_per_s"] > 0.2, f
    assert within(f["max_cartesian_error_m"], THESIS_FIGURES["max_cartesian_error_m"]), f
    assert f["slew_lag_positive_rad"] > 1.15 * f["slew_lag_negative_rad"], f


def test_the_hunting_reading_swings_the_error_on_y_by_the_thesis_static_error(
    hunting: dict[tuple[int, bool], ThesisRun],
) -> None:
    """Thesis Fig. 4.7 (target 35): "the Y-axis has a steady-state error of about 3 cm"."""
    f = hunting[(35, False)].figures
    assert within(f["rest_peak_error_y_m"], THESIS_FIGURES["static_error_y_m"]), f


def test_feedforward_smoothens_the_hunting_slew_valve(hunting: dict[tuple[int, bool], ThesisRun]) -> None:
    """Thesis sec. 4.2: "velocity feedforward did smoothen the control signal of the rotation valve"."""
    p, ff = hunting[(35, False)].figures, hunting[(35, True)].figures
    assert ff["slew_rest_reversals_per_s"] < p["slew_rest_reversals_per_s"]
    assert within(ff["approach_overshoot_m"], THESIS_FIGURES["approach_overshoot_m"]), ff
