"""The thesis' measured experiment (Hulttinen 2017, sec. 4.2, Figs. 4.4-4.11), driven as it was.

The protocol: filtered P position control per actuator with the Table 4.1 gains unscaled
(``K = 0.5, 0.7, 0.7, 0.6``, ``tau = 0.2228 s``), optionally with velocity feedforward (the
reference stroke differentiated numerically, as the thesis did), the valve overlap compensated
from the controller's own valve model without pressure feedback (the boom had no pressure
sensors then, sec. 4); quintic Cartesian trajectories with fixed times of flight: standby to
above the target in 15 s (target 11) or 20 s (35 and the others), a 10 s approach along Z and a
10 s return, then back to standby; no impedance, no rock. The figures are the thesis' own
measures: the largest Cartesian error ``|x0 - x|`` of the tool tip during the run (dynamic
accuracy), the error on Y at rest above the target (static accuracy), and the approach
overshoot (how far the tool goes below the approach's end point).

The controller is built from the public parts (:class:`~breaker.control.ActuatorController`,
:class:`~breaker.control.FilteredPGains`, :class:`~breaker.control.Quintic`, the closed-form
IK) and closed with :func:`breaker.plants.run_loop` on a :class:`~breaker.plants.sim.Simulator`
of the *plant* boom; the controller knows only the *model* boom.

What was fitted and what is held out (review B1): ``urdf/plants/thesis_boom.urdf`` is fitted on
target 35 alone (:data:`FITTED_FIGURES`): the slew's positive flow gain on its 17 cm (P), its
positive overlap on its 3 cm on Y (P), the lowering gains of the lift and tilt on its 10 cm with
feedforward (the overrunning sections' meter-out edges see the load pressure while the model
rates them at 35 bar). Targets 11, 31, 15, 23 and the shape claims (lag on positive slew
openings, the slew valve oscillating while moving, no hunting at rest, feedforward no better than
P) are held out: tests/test_thesis_experiment.py checks them and names the misses. The nominal
model driven the same way already gives 13-20 cm and the 10.7 cm overshoot with P (Table 4.1's
lag on these times of flight), so those two figures hardly discriminate; the static error, the
lag's asymmetry and the valve at rest do (the nominal model: 0.1 cm, none, hunting).
Tried and not needed for these figures: the 30 ms command delay and the hose compliance (each
changes the table by millimetres; the hose is kept for the measured 9 rad/s), slew backlash
(0 or 3 mrad: the same table), a lift lowering gain of 1.6 to 2.0 alone (overshoot 6.5 to 7 cm
only), the breaker cylinder's retract gain (no effect), a stiffer slew breakaway friction (no
hunting), counterbalance valves on the lift and tilt (under 1 mm: the meter-in side builds
150 bar while lowering and holds them wide open), a lagging pressure compensator (tried at a
35 bar margin: it makes feedforward exact, i.e. better than P, against the thesis). Structural
compliance is invisible here: the thesis computed its Cartesian error from the joint encoders
(sec. 4), as this does from the true joints.

What oscillates, and the approach overshoot, decided from the thesis' text (issue 19): the
slew valve's signal "oscillating around zero" (Fig. 4.6) is one that feedforward "did smoothen
... while the static accuracy remained practically the same"; feedforward acts only while the
reference moves, so the oscillation is one during the slew's moves, and the static error at
rest a shut valve. ``thesis_boom`` has both: its positive overlap is wider than compensated
(lag on positive openings, a rest at the dead zone's edge: 3 cm on Y at target 35), its negative
one narrower (a relay: negative moves track well, and where the reference is slow the slew runs
ahead and the demand flips across zero; the last kick leaves it in the positive dead zone, shut).
A signal crossing zero at rest needs the error to cross zero; a 3 cm static error is 100 counts
of a 16-bit slew encoder at 3 m, so quantisation or noise cannot flip it there: a valve that
hunts at rest (both overlaps narrower than compensated, the second reading of last session) has
no static error but its swing, and feedforward cannot smooth it. The 10 cm "overshoot" on Z
"during the approach movement" is the Z trace of the Cartesian error plots over the vertical
movement, the tool below its reference (the thesis' margin above the grid): with P the tool
lags below the rising reference of the return (10-11 cm here), with feedforward it runs ahead
of the falling one (10 cm); ``approach_lead_m`` keeps the approach alone (under 1 cm with P).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from breaker.control import ActuatorController, FilteredPGains, Quintic
from breaker.control.deadband import compensation_for
from breaker.errors import InvalidParameter
from breaker.kinematics import VERTICAL_PITCH, ClosedFormIK
from breaker.model import Boom, load_boom
from breaker.model.resources import urdf_dir
from breaker.model.site import Site
from breaker.plants import run_loop
from breaker.plants.sim import SimConfig, Simulator
from breaker.signals import Command, SensorSample

#: The thesis' reported figures on the real boom (sec. 4.2 and 5) (m). The text gives maxima
#: over its five targets ("up to 17 cm", "maximum ... steady-state error about 3 cm", overshoots
#: "up to 10 cm"), and the 3 cm on Y for target 35 (Fig. 4.7); no number for another target.
THESIS_FIGURES = {
    "max_cartesian_error_m": 0.17,
    "static_error_y_m": 0.03,
    "approach_overshoot_m": 0.10,
}
#: The figures ``urdf/plants/thesis_boom.urdf`` was fitted on, as (target, feedforward, figure):
#: target 35 alone, one figure per fitted value (the URDF's comments). Every other row and
#: figure of the protocol is held out: it validates the plant, these only pin its calibration.
FITTED_FIGURES = frozenset({
    (35, False, "max_cartesian_error_m"),
    (35, False, "static_error_y_m"),
    (35, True, "approach_overshoot_m"),
})
#: Times of flight standby -> above the target (s), thesis sec. 4.2; other targets take 20 s.
TRAVEL_TIMES = {11: 15.0, 35: 20.0}
APPROACH_TIME_S = 10.0
#: Rest between moves (s): the static error is read at the end of the rest above the target.
DWELL_S = 5.0
#: Start of a rest left out of the rest figures (s): the end of the move's settling.
SETTLE_S = 1.0


def load_plant(name_or_path: str) -> Boom:
    """A plant boom: a name from ``urdf/plants/`` (e.g. ``thesis_boom``), a shipped boom or a path.

    Raises:
        UnknownName: None of these.
        ModelError: The URDF is invalid.
    """
    path = urdf_dir() / "plants" / f"{name_or_path}.urdf"
    if path.is_file():
        return Boom.from_urdf(path)
    return load_boom(name_or_path)


@dataclass(frozen=True)
class Leg:
    """One segment of the protocol: a quintic (or a hold) with its name."""

    name: str
    path: Quintic


def protocol_legs(site: Site, target: int, standby: np.ndarray) -> list[Leg]:
    """The thesis' sequence for ``target``: travel, rest, approach, rest, return, rest, back, rest.

    Above the target is the site's travel height; the approach ends at the site's expected
    rock-top height (no rock is there).

    Raises:
        UnknownName: The site has no such cell.
    """
    above = site.cell_target(target, site.travel_z_m)
    down = site.cell_target(target, site.rock_top_z_m)
    t_travel = TRAVEL_TIMES.get(target, 20.0)
    plan = [
        ("travel", standby, above, t_travel), ("rest above", above, above, DWELL_S),
        ("approach", above, down, APPROACH_TIME_S), ("rest down", down, down, DWELL_S),
        ("return", down, above, APPROACH_TIME_S), ("rest up", above, above, DWELL_S),
        ("back", above, standby, t_travel), ("rest standby", standby, standby, DWELL_S),
    ]
    legs, t0 = [], 0.0
    for name, a, b, dur in plan:
        legs.append(Leg(name, Quintic(np.asarray(a, float), np.asarray(b, float), dur, t0)))
        t0 += dur
    return legs


class ThesisController:
    """Filtered P (Table 4.1) per actuator, optional velocity feedforward, on a Cartesian plan.

    Args:
        boom: The controller's model of the boom.
        legs: The plan (:func:`protocol_legs`).
        feedforward: Add the numerically differentiated stroke reference.
        dt: Control period (s).

    Attributes:
        log: Per cycle: time, x0 (reference tool tip), q_ref, spool.
    """

    def __init__(self, boom: Boom, legs: list[Leg], feedforward: bool, dt: float = 0.01):
        self.boom = boom
        self.legs = legs
        self.ik = ClosedFormIK(boom)
        gains = FilteredPGains.for_actuators(len(boom.actuators))  # Table 4.1, unscaled
        self.actuators = ActuatorController(
            gains, compensation_for(boom, pressure_scaling=False), dt, feedforward=1.0 if feedforward else 0.0
        )
        self.dt = float(dt)
        self._c_prev: np.ndarray | None = None
        self._q_ref = np.zeros(boom.nq)
        self.log: dict[str, list[np.ndarray | float]] = {"time": [], "x0": [], "q_ref": [], "spool": []}

    def leg_at(self, t: float) -> Leg:
        """The leg running at time ``t`` (the last one after the end)."""
        return next((g for g in self.legs if t < g.path.t_end), self.legs[-1])

    def step(self, sample: SensorSample) -> Command:
        """One control cycle."""
        n = len(self.boom.actuators)
        if sample.fault is not None:
            return Command.neutral(n)
        x0 = self.leg_at(sample.time).path.sample(sample.time)[0]
        self._q_ref = q_ref = self.ik.solve(x0, VERTICAL_PITCH, float(self._q_ref[0] if self._c_prev is not None else sample.q[0]))
        c_ref = self.boom.strokes(q_ref)
        c = self.boom.strokes(sample.q)
        c_dot = np.zeros(n) if self._c_prev is None else (c_ref - self._c_prev) / self.dt
        self._c_prev = c_ref
        spool = self.actuators.step(c_ref - c, c_dot)
        lg = self.log
        lg["time"].append(sample.time)
        lg["x0"].append(x0)
        lg["q_ref"].append(q_ref)
        lg["spool"].append(spool.copy())
        return Command(spool)


@dataclass
class ThesisRun:
    """One run of the protocol: the reference, the truth and the figures.

    Attributes:
        target: The cell.
        feedforward: Whether velocity feedforward was on.
        plant: The plant boom's name.
        legs: The plan.
        time: Sample times (s), shape (N,).
        x0: Reference tool tip (m), shape (N, 3).
        x: True tool tip (m), shape (N, 3).
        q_ref: Reference joints (rad), shape (N, n).
        q: True joints (rad), shape (N, n).
        spool: Valve commands (fraction of travel), shape (N, m).
        figures: The thesis' measures (:func:`figures`) and the shape indicators.
    """

    target: int
    feedforward: bool
    plant: str
    legs: list[Leg]
    time: np.ndarray
    x0: np.ndarray
    x: np.ndarray
    q_ref: np.ndarray
    q: np.ndarray
    spool: np.ndarray
    figures: dict[str, float] = field(default_factory=dict)


def run_thesis_experiment(
    model: Boom,
    plant: Boom,
    site: Site,
    target: int,
    *,
    feedforward: bool = False,
    seed: int = 0,
    sim_config: SimConfig | None = None,
) -> ThesisRun:
    """Run the thesis' protocol for one target on the simulator of ``plant``.

    Args:
        model: The controller's boom (its URDF is the controller's nominal knowledge).
        plant: The simulated boom (e.g. ``urdf/plants/thesis_boom.urdf``).
        site: The site (grid, standby pose).
        target: The cell (11 .. 66).
        feedforward: With velocity feedforward (thesis Figs. 4.8-4.11).
        seed: Seed of the sensor noise.
        sim_config: Simulator settings; the site's grid height and default sensors otherwise.

    Raises:
        UnknownName: The site has no such cell.
        InvalidParameter: The plant and the model differ in their actuators.
    """
    if plant.actuator_names != model.actuator_names:
        raise InvalidParameter("plant", plant.actuator_names, f"the model's actuators {model.actuator_names}")
    standby_q = np.array(site.standby_q, float)
    legs = protocol_legs(site, target, model.tool_position(standby_q))
    controller = ThesisController(model, legs, feedforward)
    cfg = sim_config if sim_config is not None else SimConfig(grid_top_z=site.grid_top_z_m)
    end = legs[-1].path.t_end
    xs: list[np.ndarray] = []
    qs: list[np.ndarray] = []
    sim = Simulator(plant, cfg, seed=seed, q0=standby_q)
    with sim:

        def keep(_s: SensorSample, _c: Command) -> None:
            truth = sim.truth
            xs.append(np.array(truth.tool_position))
            qs.append(np.array(truth.q))

        run_loop(sim, controller, round(end / sim.control_period), record=False, on_cycle=keep)
    lg = controller.log
    run = ThesisRun(
        target, feedforward, plant.name, legs, np.asarray(lg["time"], float), np.asarray(lg["x0"], float),
        np.asarray(xs), np.asarray(lg["q_ref"], float), np.asarray(qs), np.asarray(lg["spool"], float),
    )
    run.figures = figures(run, model)
    return run


def _window(run: ThesisRun, name: str) -> tuple[float, float]:
    leg = next(g for g in run.legs if g.name == name)
    return leg.path.t0, leg.path.t_end


def figures(run: ThesisRun, model: Boom) -> dict[str, float]:
    """The thesis' measures of a run, and indicators of the shape of its figures.

    * ``max_cartesian_error_m``: max of ``|x0 - x|`` over the run (thesis' Delta C),
    * ``static_error_y_m``: ``|y0 - y|`` at the end of the rest above the target,
    * ``static_error_m``: ``|x0 - x|`` there,
    * ``approach_overshoot_m``: how far the tool tip runs below its reference on Z (0 if never)
      over the vertical movement (approach, rest, return): the Z trace of the thesis' Cartesian
      error plots there, which it reads as the margin to keep between the commanded height and
      the grid (sec. 4.2); with P the tool lags below the rising reference of the return, with
      feedforward it runs ahead of the falling one,
    * ``approach_lead_m``: the same over the approach and the rest after it only,
    * ``slew_lag_positive_rad``, ``slew_lag_negative_rad``: the slew's largest tracking error
      while its reference moves positive, resp. negative (thesis: lag on positive openings),
    * ``slew_valve_reversals_per_s``: sign changes of the slew valve command (outside its
      overlap) per second over the run: its oscillation around zero,
    * ``slew_moving_reversals_per_s``: sign changes of the slew valve command (the deadband
      compensation jumps across zero with it) per second of the two slew moves (travel, back):
      the thesis' "oscillating around zero", which feedforward smoothed (so while moving),
    * ``slew_rest_reversals_per_s``: the same over the four rests only (each after its first
      :data:`SETTLE_S`): hunting with the reference still,
    * ``rest_peak_error_y_m``: the largest ``|y0 - y|`` over the rest above the target after
      :data:`SETTLE_S`: where the slew hunts, the amplitude a reader of the thesis' plots would
      quote as its static error,
    * ``slew_valve_rms``: the RMS of the slew valve command over the run.
    """
    t = run.time
    e = run.x0 - run.x
    out = {"max_cartesian_error_m": float(np.max(np.linalg.norm(e, axis=1)))}
    _, t_rest = _window(run, "rest above")
    k = int(np.searchsorted(t, t_rest - 1e-9)) - 1
    out["static_error_y_m"] = float(abs(e[k, 1]))
    out["static_error_m"] = float(np.linalg.norm(e[k]))
    a0, _ = _window(run, "approach")
    _, a1 = _window(run, "rest down")
    _, r1 = _window(run, "return")
    below = run.x0[:, 2] - run.x[:, 2]
    sel = (t >= a0) & (t < a1)
    out["approach_lead_m"] = float(max(0.0, np.max(below[sel])))
    sel = (t >= a0) & (t < r1)
    out["approach_overshoot_m"] = float(max(0.0, np.max(below[sel])))
    slew = 0
    dq_ref = np.gradient(run.q_ref[:, slew], t)
    err = np.abs(run.q_ref[:, slew] - run.q[:, slew])
    moving = np.abs(dq_ref) > 1e-3
    pos, neg = moving & (dq_ref > 0), moving & (dq_ref < 0)
    out["slew_lag_positive_rad"] = float(np.max(err[pos])) if pos.any() else 0.0
    out["slew_lag_negative_rad"] = float(np.max(err[neg])) if neg.any() else 0.0
    valve = model.hydraulics.actuators[slew].valve
    u = run.spool[:, slew]
    side = np.where(u > valve.overlap_extend, 1, np.where(u < -valve.overlap_retract, -1, 0))
    s = side[side != 0]
    out["slew_valve_reversals_per_s"] = float(np.count_nonzero(np.diff(s) != 0)) / float(t[-1] - t[0] + 1e-9)
    flips, moving_s = 0, 0.0
    for name in ("travel", "back"):
        m0, m1 = _window(run, name)
        sgn = np.sign(u[(t >= m0) & (t < m1)])
        sgn = sgn[sgn != 0]
        flips += int(np.count_nonzero(np.diff(sgn) != 0))
        moving_s += m1 - m0
    out["slew_moving_reversals_per_s"] = flips / moving_s
    reversals, still = 0, 0.0
    for name in ("rest above", "rest down", "rest up", "rest standby"):
        r0, r1 = _window(run, name)
        sel = (t >= r0 + SETTLE_S) & (t < r1)
        s = side[sel][side[sel] != 0]
        reversals += int(np.count_nonzero(np.diff(s) != 0))
        still += max(0.0, r1 - r0 - SETTLE_S)
        if name == "rest above":
            out["rest_peak_error_y_m"] = float(np.max(np.abs(e[sel, 1]))) if sel.any() else 0.0
    out["slew_rest_reversals_per_s"] = reversals / still if still > 0.0 else 0.0
    out["slew_valve_rms"] = float(np.sqrt(np.mean(u * u)))
    return out


def format_table(runs: list[ThesisRun]) -> str:
    """The simulated figures beside the thesis', one row per run.

    The last column says which of the row's three figures ``thesis_boom`` was fitted on
    (:data:`FITTED_FIGURES`); the others are held out (validation).
    """
    head = (
        f"{'target':>6} {'ff':>3} {'plant':<19} {'max err m':>9} {'(thesis)':>8} {'static Y m':>10} {'(thesis)':>8} "
        f"{'oversh m':>8} {'(thesis)':>8} {'lag+ rad':>8} {'lag- rad':>8} {'moving rev/s':>12} {'at rest':>7} "
        f"{'rest pk Y m':>11} {'slew rms':>8}  fitted on (thesis_boom; others held out)"
    )
    th = THESIS_FIGURES
    short = {"max_cartesian_error_m": "max err", "static_error_y_m": "static Y", "approach_overshoot_m": "oversh"}
    lines = [head]
    for r in runs:
        f = r.figures
        fitted = [short[k] for k in th if (r.target, r.feedforward, k) in FITTED_FIGURES]
        lines.append(
            f"{r.target:>6} {'on' if r.feedforward else 'off':>3} {r.plant:<19} {f['max_cartesian_error_m']:9.3f} "
            f"{th['max_cartesian_error_m']:8.2f} {f['static_error_y_m']:10.3f} {th['static_error_y_m']:8.2f} "
            f"{f['approach_overshoot_m']:8.3f} {th['approach_overshoot_m']:8.2f} {f['slew_lag_positive_rad']:8.3f} "
            f"{f['slew_lag_negative_rad']:8.3f} {f['slew_moving_reversals_per_s']:12.2f} {f['slew_rest_reversals_per_s']:7.2f} "
            f"{f['rest_peak_error_y_m']:11.3f} {f['slew_valve_rms']:8.3f}  {', '.join(fitted) if fitted else 'none'}"
        )
    return "\n".join(lines)
