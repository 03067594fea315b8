"""The bounded steps of ``breaker commission``: settings, the safety guard, rest and valve tests.

Every step drives the plant one control period at a time through :class:`Driver`, which checks
each sample against :class:`Guard` (joint and stroke limits with margins, the tool above the
grid, pressures, plant faults, the moving actuator's excursion) and, on anything implausible,
puts the valves neutral and raises :class:`~breaker.errors.CommissioningError` with the reason.

The valve test of one actuator and direction, the way a service engineer does it by hand:

1. a slow spool ramp from neutral until the joint moves (``detect_rad``): the threshold, an
   upper bracket of the overlap (the spool and the detection lag behind the ramp);
2. spool steps above that threshold, each held until the stroke speed is steady; per step the
   steady stroke speed ``c_dot`` and the meter-in chamber's pressure ``p_in``;
3. the controller's own valve law (:mod:`breaker.control.deadband`, orifice law at the
   meter-in edge) ``A_in c_dot / sqrt((p_s - p_in) / dp_n) = Q_n (u - u_0) / (1 - u_0)`` is a
   straight line in the spool ``u``: its zero is the overlap ``u_0``, its value at full travel
   the flow gain ``Q_n``, both with the standard deviations of the line fit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from breaker.errors import CommissioningError, InvalidParameter
from breaker.model import Boom
from breaker.plants.plant import Plant
from breaker.signals import Command, SensorSample


@dataclass(frozen=True)
class CommissionSettings:
    """How far, how long and how hard commissioning may drive the boom.

    Attributes:
        start_margin: Fraction of each joint's range and each stroke range a safe start pose
            keeps from both limits.
        start_clearance_m: Least tool tip height above the grid top at the start (m).
        guard_joint_margin_rad: The guard stops when a joint comes this close to a limit (rad).
        guard_stroke_margin: The same for strokes, a fraction of the stroke range.
        guard_clearance_m: The guard stops when the tool tip comes this close to the grid (m).
        guard_max_pressure_pa: Highest plausible chamber pressure (Pa).
        rest_s: Time the valves stay neutral for the rest measurement (s).
        rest_motion_rad: Largest joint motion over the rest measurement (rad).
        max_noise_pa: Largest plausible pressure noise at rest (standard deviation, Pa).
        settle_s: Neutral time before and after each valve test (s).
        ramp_rate: Spool ramp rate of the threshold search (fraction of travel per s).
        ramp_max: Largest spool the ramp reaches before the valve counts as dead.
        detect_rad: Joint motion that counts as "the stroke moves" (rad).
        step_offsets: Spool steps above the threshold (fractions of travel); the steps end early, after
            three, where the next could take the stroke past half of ``max_excursion``.
        step_s: Least time each step is held (s).
        measure_s: Window the steady speed is measured over (s): a step is held on, window by
            window, until two consecutive windows' speeds agree within ``steady_tolerance``.
        step_max_s: Longest time a step is held (s).
        steady_tolerance: Relative speed difference of two windows that counts as steady.
        max_excursion: Largest stroke excursion of one valve test, a fraction of the range.
        min_dp_pa: Floor of the metering-edge drop in the orifice law (Pa).
        overlap_band: Largest plausible overlap difference from the nominal (fraction of travel).
        flow_ratio: Plausible flow gains lie in [nominal / flow_ratio, nominal x flow_ratio].
        mass_ratio: Plausible identified body masses lie in [nominal / mass_ratio,
            nominal x mass_ratio].
        max_offset_pa: Largest plausible pressure sensor offset, as a force offset over the
            piston area (Pa).
        excitation_periods: Periods of the identification excitation.
        excitation_period_s: Its period (s).
        excitation_joint_margin_rad: Distance the excitation keeps from the joint limits (rad).
        excitation_clearance_m: Lowest tool height above the grid top of the excitation (m).
        excitation_velocity_fraction: Fraction of the URDF velocity limits it may use.
    """

    start_margin: float = 0.1
    start_clearance_m: float = 0.5
    guard_joint_margin_rad: float = 0.02
    guard_stroke_margin: float = 0.01
    guard_clearance_m: float = 0.2
    guard_max_pressure_pa: float = 3.0e7
    rest_s: float = 1.0
    rest_motion_rad: float = 0.005
    max_noise_pa: float = 5.0e5
    settle_s: float = 0.5
    ramp_rate: float = 0.05
    ramp_max: float = 0.7
    detect_rad: float = 0.002
    step_offsets: tuple[float, ...] = (0.01, 0.03, 0.05, 0.08, 0.12)
    step_s: float = 1.0
    measure_s: float = 0.5
    step_max_s: float = 4.0
    steady_tolerance: float = 0.02
    max_excursion: float = 0.2
    min_dp_pa: float = 5.0e5
    overlap_band: float = 0.3
    flow_ratio: float = 3.0
    mass_ratio: float = 3.0
    max_offset_pa: float = 3.0e6
    excitation_periods: int = 8
    excitation_period_s: float = 10.0
    excitation_joint_margin_rad: float = 0.15
    excitation_clearance_m: float = 0.8
    excitation_velocity_fraction: float = 0.6

    def __post_init__(self) -> None:
        for name in ("start_margin", "guard_stroke_margin"):
            v = getattr(self, name)
            if not (math.isfinite(v) and 0.0 <= v < 0.5):
                raise InvalidParameter(name, v, "in [0, 0.5) (fraction of the range)")
        for name in (
            "rest_s", "settle_s", "ramp_rate", "detect_rad", "step_s", "measure_s", "min_dp_pa", "max_noise_pa",
            "guard_max_pressure_pa", "rest_motion_rad", "excitation_period_s", "max_offset_pa",
        ):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise InvalidParameter(name, v, "finite and positive")
        if not 0.0 < self.ramp_max < 1.0:
            raise InvalidParameter("ramp_max", self.ramp_max, "in (0, 1) (fraction of spool travel)")
        if not self.measure_s < self.step_s <= self.step_max_s:
            raise InvalidParameter("measure_s", self.measure_s, f"shorter than step_s {self.step_s:g} s (<= step_max_s)")
        if not 0.0 < self.steady_tolerance < 1.0:
            raise InvalidParameter("steady_tolerance", self.steady_tolerance, "in (0, 1)")
        if len(self.step_offsets) < 3 or any(not 0.0 <= s < 0.5 for s in self.step_offsets):
            raise InvalidParameter("step_offsets", self.step_offsets, "three or more spool steps in [0, 0.5)")
        if not 0.0 < self.max_excursion <= 1.0:
            raise InvalidParameter("max_excursion", self.max_excursion, "in (0, 1] (fraction of the stroke range)")
        for name in ("flow_ratio", "mass_ratio"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 1.0):
                raise InvalidParameter(name, v, "a finite factor above 1")
        if self.excitation_periods < 2:
            raise InvalidParameter("excitation_periods", self.excitation_periods, "2 or more")


class Guard:
    """The bounds every commissioning sample must respect.

    Args:
        boom: The boom model (its limits and kinematics).
        settings: The margins.
        grid_top_z_m: Height of the grid top in the base frame (m).
    """

    def __init__(self, boom: Boom, settings: CommissionSettings, grid_top_z_m: float):
        self.boom = boom
        self.settings = settings
        self.grid_top_z_m = float(grid_top_z_m)
        m = settings.guard_joint_margin_rad
        self.q_lo, self.q_hi = np.asarray(boom.q_lower) + m, np.asarray(boom.q_upper) - m
        span = np.asarray(boom.c_upper) - np.asarray(boom.c_lower)
        self.c_lo = np.asarray(boom.c_lower) + settings.guard_stroke_margin * span
        self.c_hi = np.asarray(boom.c_upper) - settings.guard_stroke_margin * span

    def violation(self, sample: SensorSample) -> str | None:
        """Why ``sample`` is out of bounds, or None."""
        if sample.fault is not None:
            return f"plant fault: {sample.fault}"
        q = np.asarray(sample.q, float)
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(sample.p1)) and np.all(np.isfinite(sample.p2))):
            return "non-finite sensor values"
        for j, name in enumerate(self.boom.joint_names):
            if not self.q_lo[j] <= q[j] <= self.q_hi[j]:
                return f"joint '{name}' at {q[j]:.4g} rad left [{self.q_lo[j]:.4g}, {self.q_hi[j]:.4g}]"
        c = self.boom.strokes(q)
        for k, name in enumerate(self.boom.actuator_names):
            if not self.c_lo[k] <= c[k] <= self.c_hi[k]:
                return f"stroke of '{name}' at {c[k]:.4g} left [{self.c_lo[k]:.4g}, {self.c_hi[k]:.4g}]"
        z = float(self.boom.tool_position(q)[2])
        if z < self.grid_top_z_m + self.settings.guard_clearance_m:
            return f"tool tip at {z:.3f} m, less than {self.settings.guard_clearance_m:g} m above the grid"
        p = max(float(np.max(sample.p1)), float(np.max(sample.p2)))
        if p > self.settings.guard_max_pressure_pa:
            return f"chamber pressure {p:.4g} Pa above {self.settings.guard_max_pressure_pa:.4g} Pa"
        return None


class Driver:
    """Drives the plant cycle by cycle, every sample checked by the guard.

    Args:
        plant: The simulator or the machine.
        guard: The bounds.
    """

    def __init__(self, plant: Plant, guard: Guard):
        self.plant = plant
        self.guard = guard
        self.n = len(plant.boom.actuators)
        self.step_name = "start"
        self.sample = plant.read()

    def abort(self, reason: str) -> CommissioningError:
        """Valves neutral now, and the error to raise."""
        self.plant.safe_stop(f"commissioning {self.step_name}: {reason}")
        return CommissioningError(self.step_name, f"{reason}; valves neutral")

    def cycle(self, spool: np.ndarray | None) -> SensorSample:
        """One control period with ``spool`` (None: valves neutral); the newest sample.

        Raises:
            CommissioningError: The sample is out of bounds (the valves are then neutral).
        """
        command = Command.neutral(self.n) if spool is None else Command(np.asarray(spool, float))
        self.plant.write(command)
        self.plant.advance()
        self.sample = self.plant.read()
        why = self.guard.violation(self.sample)
        if why is not None:
            raise self.abort(why)
        return self.sample

    def hold(self, seconds: float) -> list[SensorSample]:
        """Valves neutral for ``seconds``; the samples."""
        return [self.cycle(None) for _ in range(max(1, round(seconds / self.plant.control_period)))]


@dataclass(frozen=True)
class RestMeasurement:
    """The boom at rest, valves neutral.

    Attributes:
        q: Mean joint angles (rad).
        p1: Mean piston-side pressures (Pa).
        p2: Mean rod-side pressures (Pa).
        noise_pa: Pressure noise, the largest standard deviation over all sensors (Pa).
        motion_rad: Largest joint motion over the measurement (rad).
    """

    q: np.ndarray
    p1: np.ndarray
    p2: np.ndarray
    noise_pa: float
    motion_rad: float


def measure_rest(drv: Driver, settings: CommissionSettings) -> RestMeasurement:
    """Valves neutral for ``settings.rest_s``: mean pressures, their noise, and that nothing moves.

    Raises:
        CommissioningError: The boom moves, or the pressure noise is implausible.
    """
    drv.step_name = "rest"
    samples = drv.hold(settings.rest_s)
    q = np.array([s.q for s in samples])
    p1 = np.array([s.p1 for s in samples])
    p2 = np.array([s.p2 for s in samples])
    motion = float(np.max(np.ptp(q, axis=0)))
    if motion > settings.rest_motion_rad:
        raise drv.abort(f"the boom moved {motion:.4g} rad with the valves neutral (at most {settings.rest_motion_rad:g})")
    noise = float(max(np.max(np.std(p1, axis=0)), np.max(np.std(p2, axis=0))))
    if noise > settings.max_noise_pa:
        raise drv.abort(f"pressure noise {noise:.4g} Pa at rest, above {settings.max_noise_pa:g} Pa")
    return RestMeasurement(q.mean(axis=0), p1.mean(axis=0), p2.mean(axis=0), noise, motion)


@dataclass(frozen=True)
class ValveMeasurement:
    """One valve side measured: overlap and flow gain in the controller's valve law.

    Attributes:
        actuator: The actuator's name.
        direction: ``"extend"`` (positive spool) or ``"retract"``.
        threshold: Spool at which the ramp first moved the joint (fraction of travel).
        overlap: Fitted overlap ``u_0`` (fraction of travel).
        overlap_std: Its standard deviation.
        flow: Fitted flow of one fully open edge at the nominal drop ``Q_n`` (m^3/s).
        flow_std: Its standard deviation (m^3/s).
        spool: The steps' spools.
        speed: Their steady stroke speeds (m/s; rad/s of a motor shaft), signed.
        p_in: Their mean meter-in chamber pressures (Pa).
        excursion: Largest stroke excursion from the test's start (m; rad of a shaft).
    """

    actuator: str
    direction: str
    threshold: float
    overlap: float
    overlap_std: float
    flow: float
    flow_std: float
    spool: tuple[float, ...]
    speed: tuple[float, ...]
    p_in: tuple[float, ...]
    excursion: float


def wait_rest(drv: Driver, settings: CommissionSettings, window_s: float = 0.3, max_s: float = 6.0) -> SensorSample:
    """Valves neutral until no joint moves more than ``detect_rad / 2`` over ``window_s``.

    Raises:
        CommissioningError: The boom does not come to rest within ``max_s``.
    """
    drv.hold(settings.settle_s)
    waited = 0.0
    while True:
        rows = drv.hold(window_s)
        q = np.array([r.q for r in rows])
        if float(np.max(np.ptp(q, axis=0))) <= 0.5 * settings.detect_rad:
            return rows[-1]
        waited += window_s
        if waited > max_s:
            raise drv.abort(f"the boom does not come to rest within {max_s:g} s with the valves neutral")


def fit_valve_law(u: np.ndarray, z: np.ndarray) -> tuple[float, float, float, float]:
    """The line ``z = Q_n (u - u_0) / (1 - u_0)`` through the points: ``(u_0, std, Q_n, std)``.

    ``z = a u + b`` gives ``u_0 = -b / a`` and ``Q_n = a + b`` (its value at ``u = 1``); the
    standard deviations come from the least-squares covariance of ``(a, b)``.

    Raises:
        CommissioningError: Fewer than three points, or the flow does not grow with the spool.
    """
    u, z = np.asarray(u, float), np.asarray(z, float)
    if len(u) < 3:
        raise CommissioningError("valve fit", f"{len(u)} steps; three or more are needed")
    a_mat = np.column_stack([u, np.ones_like(u)])
    (a, b), *_ = np.linalg.lstsq(a_mat, z, rcond=None)
    if not a > 0.0:
        raise CommissioningError("valve fit", f"the flow does not grow with the spool (slope {a:.4g} m^3/s)")
    r = z - a_mat @ np.array([a, b])
    s2 = float(r @ r) / max(len(u) - 2, 1)
    cov = s2 * np.linalg.inv(a_mat.T @ a_mat)
    u0 = -b / a
    grad_u0 = np.array([b / a**2, -1.0 / a])
    u0_std = float(math.sqrt(max(grad_u0 @ cov @ grad_u0, 0.0)))
    qn_std = float(math.sqrt(max(cov[0, 0] + cov[1, 1] + 2.0 * cov[0, 1], 0.0)))
    return float(u0), u0_std, float(a + b), qn_std


def edge_flow(
    speed: np.ndarray, area_in: float, area_out: float, p_in: np.ndarray, p_out: np.ndarray,
    supply_pa: np.ndarray, tank_pa: float, settings: CommissionSettings,
) -> np.ndarray:
    """``K_v x``, the opening times the edge's flow coefficient, from a steady stroke speed (m^3/(s Pa^0.5)).

    Both metering edges of the spool open alike and pass ``A v``: ``A_in v = K_v x sqrt(p_s -
    p_in)`` and ``A_out v = K_v x sqrt(p_out - p_t)``, so ``K_v x = v sqrt((A_in^2 + A_out^2) /
    (dp_in + dp_out))``, whichever edge throttles; where the fed chamber is near tank pressure
    (cavitating, refilled by its anti-cavitation valve) the meter-out edge alone.
    """
    speed = np.abs(np.asarray(speed, float))
    dp_in = np.asarray(supply_pa, float) - np.asarray(p_in, float)
    dp_out = np.maximum(np.asarray(p_out, float) - tank_pa, settings.min_dp_pa)
    both = speed * np.sqrt((area_in**2 + area_out**2) / np.maximum(dp_in + dp_out, settings.min_dp_pa))
    out_only = speed * area_out / np.sqrt(dp_out)
    cavitating = np.asarray(p_in, float) - tank_pa < settings.min_dp_pa
    out: np.ndarray = np.where(cavitating, out_only, both)
    return out


def valve_test(drv: Driver, k: int, sign: int, settings: CommissionSettings) -> ValveMeasurement:
    """Ramp, then step, valve ``k`` in direction ``sign`` (+1 extend, -1 retract), others neutral.

    Raises:
        CommissioningError: The joint never moves up to ``ramp_max``, the test leaves its bounds,
            or the fit is degenerate (the valves are then neutral).
    """
    boom = drv.plant.boom
    hyd = boom.hydraulics
    valve = hyd.actuators[k].valve
    name = boom.actuator_names[k]
    direction = "extend" if sign > 0 else "retract"
    drv.step_name = f"valve {name} {direction}"
    j = boom.joint_names.index(boom.actuators[k].joint)
    dt = drv.plant.control_period
    start = wait_rest(drv, settings)
    q0, c0 = float(start.q[j]), float(boom.strokes(np.asarray(start.q, float))[k])
    span = float(boom.c_upper[k] - boom.c_lower[k])
    area = float(boom.area_1[k] if sign > 0 else boom.area_2[k])
    # the joint's direction of motion for this stroke direction
    direction_sign = sign * (1.0 if boom.state(np.asarray(start.q, float)).J_c[k, j] > 0.0 else -1.0)
    excursion = 0.0

    def drive(u: float) -> SensorSample:
        nonlocal excursion
        spool = np.zeros(drv.n)
        spool[k] = sign * u
        s = drv.cycle(spool)
        excursion = max(excursion, abs(float(boom.strokes(np.asarray(s.q, float))[k]) - c0))
        if excursion > settings.max_excursion * span:
            raise drv.abort(f"stroke travelled {excursion:.4g}, more than {settings.max_excursion:g} of its range")
        return s

    # 1. the ramp: the threshold
    t, u = 0.0, 0.0
    while True:
        u = min(settings.ramp_rate * t, settings.ramp_max)
        s = drive(u)
        t += dt
        if direction_sign * (float(s.q[j]) - q0) > settings.detect_rad:
            break
        if u >= settings.ramp_max and t > settings.ramp_max / settings.ramp_rate + 1.0:
            raise drv.abort(f"the joint did not move up to spool {settings.ramp_max:g}: a dead valve or a stuck joint")
    threshold = u
    # 2. the steps: steady speed and both chambers' pressures
    spools, speeds, p_ins, p_outs, supplies = [], [], [], [], []
    n_meas = round(settings.measure_s / dt)

    def window_speed(rows: list[SensorSample]) -> float:
        tt = np.array([r.time for r in rows])
        cc = np.array([boom.strokes(np.asarray(r.q, float))[k] for r in rows])
        return float(np.polyfit(tt - tt[0], cc, 1)[0])

    for offset in settings.step_offsets:
        u_step = min(threshold + offset, 1.0)
        # held for step_s, then window by window until two windows agree (a heavy slew
        # accelerates for seconds), at most step_max_s
        rows = [drive(u_step) for _ in range(round((settings.step_s - settings.measure_s) / dt))]
        last = [drive(u_step) for _ in range(n_meas)]
        held = settings.step_s
        while held < settings.step_max_s:
            more = [drive(u_step) for _ in range(n_meas)]
            held += settings.measure_s
            v0, v1 = window_speed(last), window_speed(more)
            rows, last = rows + last, more
            if abs(v1 - v0) <= settings.steady_tolerance * abs(v1):
                break
        rows = last
        spools.append(u_step)
        speeds.append(window_speed(rows))
        p_ins.append(float(np.mean([(r.p1 if sign > 0 else r.p2)[k] for r in rows])))
        p_outs.append(float(np.mean([(r.p2 if sign > 0 else r.p1)[k] for r in rows])))
        supplies.append(float(np.mean([r.extra.get("supply_pressure_pa", hyd.supply_pressure) for r in rows])))
        # a fast side: once the line has three points, no step that could use up the room
        if len(spools) >= 3 and excursion + 2.0 * abs(speeds[-1]) * settings.step_s > 0.8 * settings.max_excursion * span:
            break
    drv.hold(settings.settle_s)
    # 3. the valve law through the steps
    area_out = float(boom.area_2[k] if sign > 0 else boom.area_1[k])
    z = edge_flow(
        sign * np.array(speeds), area, area_out, np.array(p_ins), np.array(p_outs), np.array(supplies),
        hyd.tank_pressure, settings,
    ) * math.sqrt(valve.nominal_pressure_drop)
    try:
        u0, u0_std, qn, qn_std = fit_valve_law(np.array(spools), z)
    except CommissioningError as err:
        raise drv.abort(err.reason) from None
    return ValveMeasurement(
        name, direction, threshold, u0, u0_std, qn, qn_std, tuple(spools), tuple(speeds), tuple(p_ins), excursion
    )
