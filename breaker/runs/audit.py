"""Everything any layer reads from a boom's files, checked at once (``breaker check``).

Loading a :class:`~breaker.model.Boom` validates the URDF and its ``breaker:`` metadata; the
other layers read more, later: the hydraulics (the simulator and the controller), the CAN
database (the driver), the position-control gains (the controller), the vertical-hammer
workspace (the sequence), the cylinders' strokes anywhere in the joint box, and the site. Each
check here raises the project's error naming the element at fault, so a boom maker hears about
a problem from ``breaker check`` instead of from a run that fails or, worse, a run that goes
wrong quietly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import minimize

from breaker.control.filtered_p import FilteredPGains, gains_from_boom
from breaker.control.gain_design import DesignRules, design_gains
from breaker.control.sequence.assembly import default_ik
from breaker.control.sequence.config import SequenceConfig
from breaker.control.stability import BreakRelease, break_release
from breaker.errors import BreakerError, ModelError, SiteError
from breaker.kinematics.closed_form import VERTICAL_PITCH, ClosedFormIK, halton
from breaker.kinematics.site_poses import resolve_poses
from breaker.kinematics.workspace import vertical_reach_test
from breaker.model import Boom, Cylinder
from breaker.model.actuator import forces_for_torques
from breaker.model.hydraulics import Hydraulics
from breaker.model.impedance_params import read_impedance
from breaker.model.site import Site
from breaker.model.stroke_bound import stroke_bound
from breaker.plants.can import CanDatabase
from breaker.runs.report import REPORT_TARGETS

#: Plausible distance (m) of a breaker boom's tool tip from its base, and of its cylinder bores.
REACH_RANGE_M = (0.5, 40.0)
BORE_RANGE_M = (0.02, 1.0)
#: Joint-box samples (besides the box's corners) on which the strokes are checked.
BOX_SAMPLES = 1024
#: Largest angle (rad) of the tool axis from vertical accepted as "the hammer can hang vertical".
VERTICAL_TOL_RAD = 1e-3
#: Stroke past a limit tolerated (m, or rad of shaft).
STROKE_TOLERANCE = 1e-6
#: A joint velocity limit this many times what the valves give at the best posture is refused
#: (a typo or a valve of another boom); one merely above it is reported (the reference boom's
#: lift limit, 0.2 rad/s, is 8 % above its pump's 120 l/min through the lift cylinder).
VELOCITY_FACTOR = 2.0
#: A joint velocity limit under this share of what the valves give at the slowest posture is
#: refused (the sequence would take minutes per move; a slip of units or digits).
SLOW_FACTOR = 0.01
#: A URDF gain under this share of the designed one is refused (:func:`check_gains`).
GAIN_FLOOR = 0.01
#: The URDF filter time constant's accepted range, as factors on the designed one.
TAU_RANGE = (0.1, 10.0)
#: Largest internal leakage at the supply pressure, as a share of the valve's nominal flow.
LEAKAGE_SHARE = 0.1
#: A stroke limit this many times the longest (or under 1 / this times the shortest) length the
#: joint box needs is refused (a slip of units).
STROKE_LIMIT_FACTOR = 2.0


@dataclass(frozen=True)
class Audit:
    """What :func:`audit` read and found.

    Attributes:
        boom: The boom.
        hydraulics: Its hydraulics.
        can: Its CAN database.
        gains: Its position-control gains.
        reach_m: Largest tool-tip distance from the base over the joint box (m).
        box_samples: Joint-box configurations the strokes were checked at.
        site: The site, when one was given.
        speed_short: Per joint whose velocity limit the valves cannot give everywhere, the share
            of the joint box where they cannot.
        feed_use: With a site, the largest share of an actuator's force the feed force takes
            over the reachable cells (at most 1).
        release: With a site: the undamped release by a break at the grid centre on the rock
            top, of the feed force and of the feed plus the percussive amplitude
            (:func:`site_break_release`).
    """

    boom: Boom
    hydraulics: Hydraulics
    can: CanDatabase
    gains: FilteredPGains
    reach_m: float
    box_samples: int
    site: Site | None
    speed_short: dict[str, float] | None = None
    feed_use: float | None = None
    release: tuple[BreakRelease, BreakRelease] | None = None

    def summary(self) -> str:
        """One line: what was checked."""
        b = self.boom
        site = f", site '{self.site.name}'" if self.site is not None else ""
        if self.feed_use is not None:
            site += f" (feed force at most {100 * self.feed_use:.0f} % of a cylinder's)"
        short = ""
        if self.speed_short:
            parts = ", ".join(f"{j} in {100 * x:.0f} %" for j, x in self.speed_short.items())
            short = f"; velocity limits above the valves' flow: {parts} of the joint box"
        return (
            f"boom '{b.name}', {b.nq} joints ({', '.join(b.joint_names)}), {len(b.actuators)} actuators; "
            f"hydraulics, DBC ({len(self.can.bindings)} bound signals), gains, vertical-hammer workspace, "
            f"strokes at {self.box_samples} joint-box samples, reach {self.reach_m:.2f} m{site}{short}{self._release()}"
        )

    def _release(self) -> str:
        if self.release is None or self.site is None:
            return ""
        (mean, peak), feed = self.release, self.site.feed_force_n
        limit = float(REPORT_TARGETS["break_lunge_m"][1])  # type: ignore[arg-type]
        verdict = "above" if peak.drop_m > limit else "within"
        return (f"; a break releases the {feed / 1e3:g} kN feed's {feed * mean.compliance_z * 100:.1f} cm of "
                f"oil-column compression at the grid centre: undamped drop {mean.drop_m * 100:.1f} cm, "
                f"{peak.drop_m * 100:.1f} cm at a blow's peak, first trough {mean.trough_s * 1e3:.0f} ms after "
                f"the break: {verdict} the {limit * 100:g} cm lunge target")


def box_samples(boom: Boom, n: int = BOX_SAMPLES) -> np.ndarray:
    """The joint box's corners and ``n`` Halton points inside it (rad), shape (2^nq + n, nq)."""
    lo, hi = boom.q_lower, boom.q_upper
    corners = np.array([[hi[j] if (k >> j) & 1 else lo[j] for j in range(boom.nq)] for k in range(2**boom.nq)])
    return np.vstack([corners, lo + halton(n, boom.nq) * (hi - lo)])


def check_sizes(boom: Boom, qs: np.ndarray) -> float:
    """Tool reach and cylinder bores of plausible size (a file in millimetres is caught).

    Returns:
        The largest tool-tip distance from the base over ``qs`` (m).

    Raises:
        ModelError: The reach or a bore is out of :data:`REACH_RANGE_M` / :data:`BORE_RANGE_M`.
    """
    reach = max(float(np.linalg.norm(boom.tool_position(q))) for q in qs)
    hint = "; URDF lengths are metres (a file in millimetres is 1000 times too large)"
    if not REACH_RANGE_M[0] <= reach <= REACH_RANGE_M[1]:
        raise ModelError(
            f"tool '{boom.description.tool_link}'",
            round(reach, 3),
            f"tool tip up to {reach:.4g} m from the base: implausible for a breaker boom "
            f"({REACH_RANGE_M[0]:g}..{REACH_RANGE_M[1]:g} m){hint}",
        )
    for spec in boom.description.actuators:
        if spec.kind == "cylinder" and not BORE_RANGE_M[0] <= spec.bore_m <= BORE_RANGE_M[1]:
            raise ModelError(
                f"actuator '{spec.name}' breaker:bore",
                spec.bore_m,
                f"bore {spec.bore_m:.4g} m is implausible ({BORE_RANGE_M[0]:g}..{BORE_RANGE_M[1]:g} m){hint}",
            )
    return reach


def check_vertical(boom: Boom, qs: np.ndarray) -> np.ndarray:
    """The hammer can hang vertical (tool axis along -Z) somewhere inside the joint limits.

    Returns:
        A configuration (rad) with the tool axis vertical.

    Raises:
        ModelError: Nowhere in the joint box does the tool axis point down, naming the axis
            and how near vertical it gets.
    """

    def up(q: np.ndarray) -> float:
        return 1.0 + float(boom.tool_axis(q)[2])  # 0 when the axis points straight down

    best = min(qs, key=up)
    res = minimize(up, best, method="L-BFGS-B", bounds=list(zip(boom.q_lower, boom.q_upper, strict=True)))
    q = np.asarray(res.x if res.fun < up(best) else best, dtype=float)
    angle = math.acos(max(-1.0, min(1.0, -float(boom.tool_axis(q)[2]))))
    if angle > VERTICAL_TOL_RAD:
        axis = boom.description.tool_axis
        raise ModelError(
            "breaker:tool",
            list(axis),
            f"no vertical-hammer workspace: within the joint limits the tool axis comes no nearer "
            f"than {math.degrees(angle):.1f} deg to pointing down (the axis is in the tool link's "
            "frame; is its sign right?)",
        )
    return q


def check_strokes_over_box(boom: Boom, qs: np.ndarray) -> None:
    """Every actuator's stroke stays inside its limits everywhere in the joint box: exactly
    (:func:`breaker.model.stroke_bound.stroke_bound`: closed forms for motors, cylinders on
    their joint and linkages, a proved branch and bound for cylinders spanning several joints),
    not on samples.

    Args:
        boom: The boom.
        qs: Joint-box samples (rad): only for the share of the box past the limits in the message.

    Raises:
        ModelError: An actuator leaves its stroke limits, naming it, the worst stroke, a joint
            configuration where that happens and the share of the samples that do.
    """
    tol = STROKE_TOLERANCE
    c: np.ndarray | None = None
    for k, act in enumerate(boom.actuators):
        b = stroke_bound(boom, k)
        if act.kind == "cylinder" and (act.upper > STROKE_LIMIT_FACTOR * b.highest or act.lower < b.lowest / STROKE_LIMIT_FACTOR):
            raise ModelError(
                f"actuator '{act.name}' breaker:stroke",
                (act.lower, act.upper),
                f"implausible for the joint box, which needs [{b.lowest:.4g}, {b.highest:.4g}] m (a slip of units?)",
            )
        low, high = b.lowest < act.lower - tol, b.highest > act.upper + tol
        if not (low or high):
            continue
        if c is None:
            c = np.array([boom.strokes(q) for q in qs])
        out = (c[:, k] < act.lower - tol) | (c[:, k] > act.upper + tol)
        worst, q = (b.lowest, b.q_lowest) if (act.lower - b.lowest) >= (b.highest - act.upper) else (b.highest, b.q_highest)
        raise ModelError(
            f"actuator '{act.name}'",
            round(float(worst), 4),
            f"stroke leaves [{act.lower:.4g}, {act.upper:.4g}] in the joint box (exact range "
            f"[{b.lowest:.4f}, {b.highest:.4f}]; {100.0 * out.mean():.1f} % of the joint box samples), "
            f"worst at q = {np.round(np.array(q), 3).tolist()} rad",
        )


def check_gains(boom: Boom, gains: FilteredPGains) -> None:
    """The URDF's position-control gains against the design from the same URDF
    (:func:`breaker.control.gain_design.design_gains`): a gain at or past the design's gain
    margin times the designed one puts the loop at its stability limit; one a hundred times
    below, or a filter ten times off, is a slip of digits or units.

    Raises:
        ModelError: Naming the actuator's ``<breaker:position_control>`` and the designed value.
    """
    design = design_gains(boom)
    margin = DesignRules().gain_margin
    for ch, k, tau in zip(design.channels, gains.gain, gains.tau, strict=True):
        el = f"actuator '{ch.actuator}' breaker:position_control"
        if k >= margin * ch.gain or k < GAIN_FLOOR * ch.gain:
            raise ModelError(
                el, float(k), f"gain (1/s) must lie in [{GAIN_FLOOR * ch.gain:.4g}, {margin * ch.gain:.4g}): the design from "
                f"this URDF is {ch.gain:.4g} with gain margin {margin:g} (`breaker tune` writes it)",
            )
        if not TAU_RANGE[0] * ch.tau <= tau <= TAU_RANGE[1] * ch.tau:
            raise ModelError(
                el, float(tau), f"tau (s) must lie within x{TAU_RANGE[0]:g}..x{TAU_RANGE[1]:g} of the designed "
                f"2 / omega_h,min = {ch.tau:.4g} s (`breaker tune` writes it)",
            )


def check_leakage(boom: Boom, hydraulics: Hydraulics) -> None:
    """Each chamber's internal leakage at the supply pressure is a small share of its valve's flow.

    Raises:
        ModelError: A leakage coefficient passing more than :data:`LEAKAGE_SHARE` of the valve's
            nominal flow at the supply pressure (a slip of units: m^3/(s Pa)).
    """
    dp = hydraulics.supply_pressure - hydraulics.tank_pressure
    for act in hydraulics.actuators:
        flow = act.chambers.leakage * dp
        if flow > LEAKAGE_SHARE * act.valve.nominal_flow:
            raise ModelError(
                f"actuator '{act.name}' breaker:chambers",
                act.chambers.leakage,
                f"leakage (m^3/(s Pa)) passes {flow * 6e4:.3g} l/min at the supply pressure, over "
                f"{100 * LEAKAGE_SHARE:g} % of the valve's {act.valve.nominal_flow * 6e4:.3g} l/min",
            )


def joint_speed_capacity(boom: Boom, q: np.ndarray) -> np.ndarray:
    """The fastest each joint can move alone at ``q`` (rad/s), in its slower direction.

    Each actuator whose stroke the joint moves (J_c column) is fed by its valve at the supply's
    drop, ``K_v sqrt(p_s - p_t)`` (at most the pump's flow), over the area its motion fills; the
    actuators that move together share the pump. The same flow rule as ``breaker tune``.
    """
    h = boom.hydraulics
    jc = boom.state(q).J_c
    out = np.empty(boom.nq)
    for i in range(boom.nq):
        rows = np.flatnonzero(np.abs(jc[:, i]) > 1e-12)
        speed = math.inf
        for sign in (1.0, -1.0):
            pump = 0.0
            for k in rows:
                valve = h.actuators[k].valve
                q_valve = min(valve.nominal_flow / math.sqrt(valve.nominal_pressure_drop)
                              * math.sqrt(h.supply_pressure - h.tank_pressure), h.pump_flow)
                area = boom.area_1[k] if sign * jc[k, i] > 0.0 else boom.area_2[k]
                speed = min(speed, q_valve / (area * abs(jc[k, i])))
                pump += area * abs(jc[k, i])
            speed = min(speed, h.pump_flow / pump)
        out[i] = speed
    return out


def check_velocity_limits(boom: Boom, qs: np.ndarray) -> np.ndarray:
    """The URDF's joint velocity limits can be reached with the valves' flow somewhere in the box.

    The IK and the trajectories plan up to ``<limit velocity>``; a limit no posture can deliver
    is a typo or a valve sized for another boom.

    Returns:
        Per joint, the share of ``qs`` where the limit exceeds the valves' capacity.

    Raises:
        ModelError: A joint's limit exceeds what its actuators' valves give everywhere.
    """
    cap = np.array([joint_speed_capacity(boom, q) for q in qs])
    for i, name in enumerate(boom.joint_names):
        best = float(cap[:, i].max())
        if boom.v_max[i] > VELOCITY_FACTOR * best:
            raise ModelError(
                f"joint '{name}' <limit velocity>",
                float(boom.v_max[i]),
                f"rad/s is over {VELOCITY_FACTOR:g} x what the valves give anywhere in the joint box "
                f"(at most {best:.4g} rad/s from the valve and pump flow over the cylinder areas)",
            )
        worst = float(cap[:, i].min())
        if boom.v_max[i] < SLOW_FACTOR * worst:
            raise ModelError(
                f"joint '{name}' <limit velocity>",
                float(boom.v_max[i]),
                f"rad/s is under {SLOW_FACTOR:g} x what the valves give at the slowest posture "
                f"({worst:.4g} rad/s): the boom could not move through its workspace (units?)",
            )
    return np.asarray((cap < boom.v_max).mean(axis=0))


def feed_force_margins(boom: Boom, site: Site) -> dict[int, tuple[str, float]]:
    """Per reachable cell, the actuator nearest its force limit while feeding the site's force.

    At the cell's rock-top pose (hammer vertical) the actuators hold gravity and the rock's
    reaction ``feed_force_n`` up the tool: ``f = J_c^-T (G - J_z^T F)``, each against what the
    supply pressure gives on its areas (push ``p_s A1 - p_t A2``, pull ``p_s A2 - p_t A1``).

    Returns:
        Cell -> (actuator, used share of its force capacity; above 1 is unachievable).
    """
    h = boom.hydraulics
    try:
        ik = ClosedFormIK(boom)
    except ModelError:
        return {}
    out: dict[int, tuple[str, float]] = {}
    for n in site.cell_numbers():
        try:
            q = ik.solve(site.cell_target(n, site.rock_top_z_m))
        except BreakerError:  # an unreachable cell has no feed to check
            continue
        s = boom.state(q)
        tau = s.gravity - s.J_task[2] * site.feed_force_n
        f = forces_for_torques(s.J_c, tau)
        worst = ("", -math.inf)
        for k, act in enumerate(boom.actuators):
            if not isinstance(act, Cylinder):
                continue
            a1, a2 = float(boom.area_1[k]), float(boom.area_2[k])
            cap = h.supply_pressure * a1 - h.tank_pressure * a2 if f[k] >= 0 else h.supply_pressure * a2 - h.tank_pressure * a1
            use = abs(float(f[k])) / cap
            if use > worst[1]:
                worst = (act.name, use)
        out[n] = worst
    return out


def check_feed_force(boom: Boom, site: Site) -> dict[int, tuple[str, float]]:
    """The site's feed force is within the cylinders' force at every reachable cell.

    Returns:
        :func:`feed_force_margins`.

    Raises:
        SiteError: Some cell needs more force than an actuator has, naming the cells, the
            actuator and the share it would need.
    """
    margins = feed_force_margins(boom, site)
    short = {n: m for n, m in margins.items() if m[1] > 1.0}
    if short:
        n, (act, use) = max(short.items(), key=lambda kv: kv[1][1])
        raise SiteError(
            "hammer.feed_force_n",
            site.feed_force_n,
            f"is more than the cylinders can push at cells {sorted(short)}: at cell {n} "
            f"'{act}' would need {100 * use:.0f} % of its force at the supply pressure",
            site.path,
        )
    return margins


def check_site(site: Site, boom: Boom) -> None:
    """The site is laid out for this boom and its poses fit it.

    Raises:
        SiteError: The site's ``boom`` names another boom, or a pose does not fit.
    """
    if site.boom != boom.name:
        raise SiteError("boom", site.boom, f"the site is laid out for another boom than '{boom.name}'", site.path)
    resolve_poses(site, boom).check_boom(boom)


def check_grid_reach(boom: Boom, site: Site, reach_m: float) -> tuple[int, ...]:
    """Some cell of the grid can be reached at the rock top with the hammer vertical.

    Args:
        boom: The boom.
        site: Its site.
        reach_m: The tool tip's largest distance from the base over the joint box (m).

    Returns:
        The reachable cells (a grid partly out of reach is the sequence's to report per target).

    Raises:
        SiteError: No cell is reachable, naming the nearest cell, its distance and the reach
            (and a hint at units for a grid thousands of metres away).
    """
    test = vertical_reach_test(boom)
    ok = tuple(n for n in site.cell_numbers() if test(site.cell_target(n, site.rock_top_z_m)))
    if ok:
        return ok
    dist = {n: float(np.linalg.norm(site.cell_target(n, site.rock_top_z_m))) for n in site.cell_numbers()}
    near = min(dist, key=lambda n: dist[n])
    hint = " (site lengths are metres: a file in millimetres is 1000 times too large)" if dist[near] > 100.0 * reach_m else ""
    raise SiteError(
        "grid.center_m",
        list(site.grid_center_m),
        f"no cell of the {site.rows} x {site.columns} grid is reachable at the rock top "
        f"(z {site.rock_top_z_m:g} m) with the hammer vertical: the nearest, cell {near}, is "
        f"{dist[near]:.3g} m from the base, the tool reaches at most {reach_m:.3g} m{hint}; "
        "place the grid within reach",
        site.path,
    )


def site_break_release(boom: Boom, site: Site) -> tuple[BreakRelease, BreakRelease]:
    """The undamped release by a break at the grid centre on the rock top: of the site's feed
    force, and of the feed plus the hammer's percussive amplitude (a break at a blow's peak)."""
    centre = np.array([*site.grid_center_m, site.rock_top_z_m])
    q = default_ik(boom, site, SequenceConfig()).solve(centre, VERTICAL_PITCH, float(site.standby_q[0]), True)
    peak = site.feed_force_n + boom.hydraulics.hammer.percussive_force
    return break_release(boom, q, site.feed_force_n), break_release(boom, q, peak)


def audit(boom: Boom, site: Site | None = None) -> Audit:
    """Run every check on a loaded boom (and its site).

    Raises:
        ModelError: The boom's hydraulics, DBC, gains, sizes, workspace, strokes or velocity
            limits are at fault.
        SiteError: The site does not belong to or fit the boom, or its feed force is more
            than the cylinders can push.
    """
    hydraulics = boom.hydraulics
    read_impedance(boom.description)  # the sequence's admittance, when the URDF gives it
    can = CanDatabase.for_boom(boom)
    gains = gains_from_boom(boom)
    check_gains(boom, gains)
    check_leakage(boom, hydraulics)
    qs = box_samples(boom)
    reach = check_sizes(boom, qs)
    check_strokes_over_box(boom, qs)
    check_vertical(boom, qs[:: max(1, len(qs) // 256)])
    share = check_velocity_limits(boom, qs[:: max(1, len(qs) // 256)])
    short = {j: float(x) for j, x in zip(boom.joint_names, share, strict=True) if x > 0.0}
    feed = None
    release = None
    if site is not None:
        check_site(site, boom)
        site = resolve_poses(site, boom)  # poses given as tool positions become joint angles
        check_grid_reach(boom, site, reach)
        margins = check_feed_force(boom, site)
        feed = max((m[1] for m in margins.values()), default=None)
        release = site_break_release(boom, site)
    return Audit(boom, hydraulics, can, gains, reach, len(qs), site, short, feed, release)
