"""The thesis' measured experiment on the reconstructed plant (urdf/plants/thesis_boom.urdf):
what it was fitted on, and what validates it (review B1).

Fitted (regression tests: they pin the calibration and validate nothing): target 35 alone, one
figure per fitted value (``FITTED_FIGURES``, the URDF's comments): the 17 cm maximum Cartesian
error with P (the slew's positive flow gain), the 3 cm static error on Y with P (its positive
overlap), the 10 cm approach overshoot with feedforward (the lift's and tilt's lowering gains);
and the slew's hydraulic frequency (the hoses) to the thesis' measured 0.7 s period.

Held out (validation), against the thesis' own words (Hulttinen 2017, sec. 4.2 and 5), which
give maxima over its five targets (11, 35, 31, 15, 23): each target's maximum error, static
error and overshoot at most 17 cm / 3 cm / 10 cm plus 30 % (the "up to"), and, as issue 19 reads
Figs. 4.4-4.5, target 11 within 30 % of 17 cm and 10 cm; the lag on positive slew openings; the
slew valve's signal oscillating around zero during the moves at Table 4.1 gains (Fig. 4.6),
smoothed by feedforward; at rest a shut valve with a static error (no hunting); feedforward no
better than P. The misses are strict xfails naming the figure, so a refit that mends (or a change
that breaks) them shows. The nominal model driven as the plant misses the shape claims, so these
checks can fail (and its P maximum error and overshoot, 13-20 cm and 10.7 cm, show those two
figures come from the protocol and Table 4.1 more than from the plant).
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
    FITTED_FIGURES,
    THESIS_FIGURES,
    ThesisRun,
    format_table,
    load_plant,
    run_thesis_experiment,
)
from breaker.runs.thesis_plots import write_thesis_plots

#: The thesis' five targets (Figs. 4.4-4.11, Appendix B); 35 is the fitted one.
TARGETS = (35, 11, 31, 15, 23)
HELD_OUT = (11, 31, 15, 23)


def miss(reason: str) -> pytest.MarkDecorator:
    """A held-out figure the plant does not reproduce (measured 2026-12-15, 35-only fit)."""
    return pytest.mark.xfail(strict=True, reason=f"held-out miss: {reason}")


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


def moving_flips(run: ThesisRun) -> float:
    """Sign changes of the slew valve command over the two slew moves (travel, back)."""
    moving_s = sum(g.path.duration for g in run.legs if g.name in ("travel", "back"))
    return run.figures["slew_moving_reversals_per_s"] * moving_s


# ---------------------------------------------------------------- fitted: regression only


def test_fitted_figures_are_target_35s_and_hold(runs: dict[tuple[int, bool], ThesisRun]) -> None:
    """Regression: the calibration on target 35 (P: max error, static Y; feedforward: overshoot)."""
    assert {t for t, _, _ in FITTED_FIGURES} == {35}
    for target, feedforward, figure in FITTED_FIGURES:
        value = runs[(target, feedforward)].figures[figure]
        assert within(value, THESIS_FIGURES[figure], rel=0.1), (target, feedforward, figure, value)


def test_the_table_names_what_was_fitted(runs: dict[tuple[int, bool], ThesisRun]) -> None:
    lines = format_table([runs[(35, False)], runs[(35, True)], runs[(11, False)]]).splitlines()
    assert lines[1].endswith("max err, static Y") and lines[2].endswith("oversh") and lines[3].endswith("none")


def test_plant_slew_frequency_is_the_thesis_measured_one() -> None:
    """Fitted (the hoses): omega_h^2 = D^2 N^2 (1/C_A + 1/C_B) / J at the thesis' farthest target
    (31), from the URDF, against the measured 0.7 s period."""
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


# ---------------------------------------------------------------- held out: validation


@pytest.mark.parametrize(
    ("target", "feedforward"),
    [
        pytest.param(11, False, marks=miss("target 11's maximum error with P is 0.237 m, above 1.3 x 17 cm")),
        *[(t, ff) for t in HELD_OUT for ff in (False, True) if (t, ff) != (11, False)],
    ],
)
def test_held_out_targets_stay_within_the_thesis_maxima(
    runs: dict[tuple[int, bool], ThesisRun], target: int, feedforward: bool
) -> None:
    """The thesis' "up to 17 cm", "maximum ... steady-state error about 3 cm" (the Cartesian one,
    sec. 5) and overshoots "up to 10 cm", each with its 30 %."""
    f = runs[(target, feedforward)].figures
    assert f["max_cartesian_error_m"] <= 1.3 * THESIS_FIGURES["max_cartesian_error_m"], f
    assert f["static_error_m"] <= 1.3 * THESIS_FIGURES["static_error_y_m"], f
    assert f["approach_overshoot_m"] <= 1.3 * THESIS_FIGURES["approach_overshoot_m"], f


@pytest.mark.parametrize(
    "figure",
    [
        pytest.param("max_cartesian_error_m", marks=miss("0.237 m with P against 17 cm (+39 %)")),
        pytest.param("static_error_y_m", marks=miss(
            "0.4 cm with P against 3 cm; the thesis gives no number for 11 (Fig. 4.5 is an image), and "
            "the URDF's slew comment argues the same angle shows half on Y at 11's radius"
        )),
        "approach_overshoot_m",
    ],
)
def test_target_11_reproduces_the_thesis_figures_with_p(runs: dict[tuple[int, bool], ThesisRun], figure: str) -> None:
    """Issue 19's reading of Figs. 4.4-4.5: the three figures at target 11 within 30 %."""
    assert within(runs[(11, False)].figures[figure], THESIS_FIGURES[figure]), runs[(11, False)].figures


def test_the_worst_static_error_over_the_targets_is_the_fitted_one(runs: dict[tuple[int, bool], ThesisRun]) -> None:
    """Sec. 5: "the maximum Cartesian steady-state error was about 3 centimeters": no held-out
    target's static error exceeds target 35's (whose 3 cm on Y was fitted)."""
    worst = max(runs[(t, ff)].figures["static_error_m"] for t in HELD_OUT for ff in (False, True))
    assert worst <= runs[(35, False)].figures["static_error_m"], worst


@pytest.mark.parametrize("target", TARGETS)
def test_slew_lags_more_on_positive_openings(runs: dict[tuple[int, bool], ThesisRun], target: int) -> None:
    """Sec. 4.2: "significant lag on positive openings" while "the negative openings seem to
    track position well during motion"."""
    f = runs[(target, False)].figures
    assert f["slew_lag_positive_rad"] > 1.15 * f["slew_lag_negative_rad"], f


FF_WORSE = {35: "8 % better (0.154 against 0.167 m)", 11: "0.161 against 0.237 m", 31: "0.149 against 0.186 m"}


@pytest.mark.parametrize(
    "target", [pytest.param(t, marks=miss(f"feedforward better than P at {t}: {FF_WORSE[t]}")) if t in FF_WORSE else t for t in TARGETS]
)
def test_feedforward_is_no_better_than_p(runs: dict[tuple[int, bool], ThesisRun], target: int) -> None:
    """Thesis: "a slightly negative effect on the dynamic accuracy"."""
    p = runs[(target, False)].figures["max_cartesian_error_m"]
    ff = runs[(target, True)].figures["max_cartesian_error_m"]
    assert p <= ff <= 1.3 * THESIS_FIGURES["max_cartesian_error_m"], (p, ff)


@pytest.mark.parametrize("target", TARGETS)
def test_slew_valve_oscillates_around_zero_while_moving(runs: dict[tuple[int, bool], ThesisRun], target: int) -> None:
    """Fig. 4.6 at Table 4.1 gains: more sign changes than the two moves' own two."""
    assert moving_flips(runs[(target, False)]) >= 3, runs[(target, False)].figures


@pytest.mark.parametrize(
    "target",
    [pytest.param(t, marks=miss(f"as many reversals with feedforward as without at {t} (3)")) if t in (35, 15) else t for t in TARGETS],
)
def test_feedforward_smoothens_the_slew_valve(runs: dict[tuple[int, bool], ThesisRun], target: int) -> None:
    """Sec. 4.2: "velocity feedforward did smoothen the control signal of the rotation valve"."""
    assert moving_flips(runs[(target, True)]) < moving_flips(runs[(target, False)])


def test_the_nominal_model_as_plant_misses_the_shape_claims() -> None:
    """The checks above can fail: the controller's own model driven as the plant has no static
    error, a symmetric slew lag and a slew valve hunting at rest (target 35, P)."""
    model = breaker.load_boom("x88_540r")
    f = run_thesis_experiment(model, model, default_site("x88_540r"), 35).figures
    assert not within(f["static_error_y_m"], THESIS_FIGURES["static_error_y_m"]), f
    assert not f["slew_lag_positive_rad"] > 1.15 * f["slew_lag_negative_rad"], f
    assert f["slew_rest_reversals_per_s"] > 0.0, f


def test_the_oscillation_is_the_overcompensated_negative_overlap() -> None:
    """With the plant's negative overlap set to the model's (no relay), one sign change per move at most."""
    model = breaker.load_boom("x88_540r")
    xml = load_plant("thesis_boom").description.xml.replace('overlap_retract="0.172"', 'overlap_retract="0.18"')
    assert 'overlap_retract="0.18"' in xml
    plant = Boom.from_xml(xml)
    run = run_thesis_experiment(model, plant, default_site("x88_540r"), 35)
    moving_s = sum(g.path.duration for g in run.legs if g.name in ("travel", "back"))
    assert run.figures["slew_moving_reversals_per_s"] * moving_s <= 2


@pytest.mark.parametrize(
    ("target", "feedforward"),
    [
        pytest.param(t, ff, marks=miss("one reversal at rest at 11 with feedforward")) if (t, ff) == (11, True) else (t, ff)
        for t in TARGETS
        for ff in (False, True)
    ],
)
def test_at_rest_the_slew_valve_is_shut_on_its_positive_side(
    runs: dict[tuple[int, bool], ThesisRun], target: int, feedforward: bool
) -> None:
    """Sec. 4.2: a "notable steady-state error at rest", the same with feedforward: no hunting;
    at each rest's end the spool between the compensated edge (the model's overlap) and the real
    one plus its notch, with the error positive (any negative error opens the overcompensated
    negative side)."""
    model = breaker.load_boom("x88_540r")
    v_model = model.hydraulics.actuators[0].valve
    v_plant = read_hydraulics(load_plant("thesis_boom").description).actuators[0].valve
    assert v_model.overlap_retract > v_plant.overlap_retract and v_model.overlap_extend < v_plant.overlap_extend
    run = runs[(target, feedforward)]
    for leg in run.legs:
        if not leg.name.startswith("rest"):
            continue
        k = int(np.searchsorted(run.time, leg.path.t_end - 1e-9)) - 1
        assert run.q_ref[k, 0] - run.q[k, 0] > 0.0, leg.name
        assert v_model.overlap_extend <= run.spool[k, 0] <= v_plant.overlap_extend + v_plant.notch_extend, leg.name
    assert run.figures["slew_rest_reversals_per_s"] == 0.0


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
