"""The valve test of ``breaker commission``: one valve side's overlap and flow gain by spool steps.

The way a service engineer does it by hand, on one actuator and direction, the others neutral,
every sample through the :class:`~breaker.runs.commission_steps.Driver` and its guard:

1. a slow spool ramp from neutral until the joint moves (``detect_rad``): the threshold, an
   upper bracket of the overlap (the spool and the detection lag behind the ramp);
2. spool steps above that threshold, each held until the stroke speed is steady; per step the
   steady stroke speed ``c_dot`` and the meter-in chamber's pressure ``p_in``;
3. the controller's own valve law (:mod:`breaker.control.deadband`, orifice law at the
   meter-in edge) ``A_in c_dot / sqrt((p_s - p_in) / dp_n) = Q_n (u - u_0) / (1 - u_0)`` is a
   straight line in the spool ``u``: its zero is the overlap ``u_0``, its value at full travel
   the flow gain ``Q_n``, both with the standard deviations of the line fit.

The test's travel budget is ``max_excursion`` of the range from where the test started, counted
in the stroke of a cylinder and in the joint angle of a motor (a slew's shaft turns a gear ratio
faster than what it moves). Within it the steps plan to use ``travel_margin`` of the budget: a
step is held only while the next window's travel at the speed measured fits into the remaining
room (the hold is bounded by the remaining travel, not by a clock alone); a step whose least
hold would not fit drives the actuator back to the test's start first, with the opposite spool
(at most ``max_returns`` times). A fast, heavy slew whose speed oscillates (two windows never
agree) thus gets its steps without leaving the budget; a real overrun (the plan failed: travel
past the budget itself) still puts the valves neutral and aborts.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from breaker.errors import CommissioningError
from breaker.model.actuator import RotaryMotor
from breaker.runs.commission_steps import CommissionSettings, Driver, wait_rest
from breaker.signals import SensorSample

#: Samples over which the hold's bound estimates the current speed.
_SPEED_SAMPLES = 5
#: Time the planner allows an actuator to stop after its valve closes (s).
_STOP_S = 0.3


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
        excursion: Largest excursion from the test's start (m of a cylinder's stroke; rad of a
            motor's joint).
        returns: How often the test drove back to its start to make room for a step.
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
    returns: int = 0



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


class _Travel:
    """The test's travel: ``sign`` x the stroke from its start, scaled to the joint angle of a motor."""

    def __init__(self, drv: Driver, k: int, sign: int, start: SensorSample, settings: CommissionSettings):
        boom = drv.boom
        actuator = boom.actuators[k]
        self.boom, self.k, self.sign = boom, k, sign
        self.scale = 1.0 / actuator.gear_ratio if isinstance(actuator, RotaryMotor) else 1.0
        self.unit = "rad of its joint" if isinstance(actuator, RotaryMotor) else "m of its stroke"
        self.c0 = self.stroke(start)
        self.budget = settings.max_excursion * float(boom.c_upper[k] - boom.c_lower[k]) * self.scale
        self.plan = settings.travel_margin * self.budget
        self.excursion = 0.0

    def stroke(self, s: SensorSample) -> float:
        return float(self.boom.strokes(np.asarray(s.q, float))[self.k])

    def progress(self, s: SensorSample) -> float:
        """How far ``s`` is from the start in the test's direction (m; rad of a motor's joint)."""
        return self.sign * (self.stroke(s) - self.c0) * self.scale


def valve_test(drv: Driver, k: int, sign: int, settings: CommissionSettings) -> ValveMeasurement:
    """Ramp, then step, valve ``k`` in direction ``sign`` (+1 extend, -1 retract), others neutral.

    Raises:
        CommissioningError: The joint never moves up to ``ramp_max``, the test leaves its bounds
            (its travel budget among them), or the fit is degenerate (the valves are then neutral).
    """
    boom = drv.boom
    hyd = boom.hydraulics
    valve = hyd.actuators[k].valve
    name = boom.actuator_names[k]
    direction = "extend" if sign > 0 else "retract"
    drv.step_name = f"valve {name} {direction}"
    j = boom.joint_names.index(boom.actuators[k].joint)
    dt = drv.plant.control_period
    start = wait_rest(drv, settings)
    q0 = float(start.q[j])
    travel = _Travel(drv, k, sign, start, settings)
    area = float(boom.area_1[k] if sign > 0 else boom.area_2[k])
    # the joint's direction of motion for this stroke direction
    direction_sign = sign * (1.0 if boom.state(np.asarray(start.q, float)).J_c[k, j] > 0.0 else -1.0)

    def drive(u: float, side: int = sign) -> SensorSample:
        spool = np.zeros(drv.n)
        spool[k] = side * u
        s = drv.cycle(spool)
        travel.excursion = max(travel.excursion, abs(travel.progress(s)))
        if travel.excursion > travel.budget:
            raise drv.abort(
                f"{name} travelled {travel.excursion:.4g} {travel.unit}, more than {settings.max_excursion:g} of its range"
            )
        return s

    def room(s: SensorSample) -> float:
        return travel.plan - travel.progress(s)

    def held(u: float, n: int) -> list[SensorSample] | None:
        """``n`` cycles at spool ``u``; None (valve neutral) where the rest would not fit the room."""
        rows: list[SensorSample] = []
        for i in range(n):
            rows.append(drive(u))
            if len(rows) > _SPEED_SAMPLES:
                v = (travel.progress(rows[-1]) - travel.progress(rows[-1 - _SPEED_SAMPLES])) / (_SPEED_SAMPLES * dt)
                if max(v, 0.0) * ((n - 1 - i) * dt + _STOP_S) > room(rows[-1]):
                    return None
        return rows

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
    spools: list[float] = []
    speeds: list[float] = []
    p_ins: list[float] = []
    p_outs: list[float] = []
    supplies: list[float] = []
    n_meas = round(settings.measure_s / dt)
    n_first = round((settings.step_s - settings.measure_s) / dt) + n_meas
    returns = 0

    def window_speed(rows: list[SensorSample]) -> float:
        tt = np.array([r.time for r in rows])
        cc = np.array([travel.stroke(r) for r in rows])
        return float(np.polyfit(tt - tt[0], cc, 1)[0])

    def step(u_step: float) -> list[SensorSample] | None:
        """Hold ``u_step`` until steady or out of room: the measurement window, None if cut short."""
        first = held(u_step, n_first)
        if first is None:
            return None
        last, w, t_held = first[-n_meas:], n_meas, settings.step_s
        while t_held < settings.step_max_s:
            v = abs(window_speed(last)) * travel.scale
            if v * (w * dt + _STOP_S) > room(last[-1]):
                break  # no room for another window: the longest tail there is
            more = held(u_step, w)
            if more is None:
                break
            t_held += w * dt
            v0, v1 = window_speed(last), window_speed(more)
            last = last + more
            if abs(v1 - v0) <= settings.steady_tolerance * abs(v1):
                break
            w = len(last)  # an oscillating speed: windows twice as long
        return last

    i, retried = 0, False
    offsets = settings.step_offsets
    while i < len(offsets):
        u_step = min(threshold + offsets[i], 1.0)
        if speeds:  # the least hold's travel at this spool, from the last step's speed (conservative)
            ratio = (u_step - threshold) / max(spools[-1] - threshold, 1e-3)
            need = abs(speeds[-1]) * travel.scale * ratio * (settings.step_s + _STOP_S)
            if need > room(drv.sample):
                if returns < settings.max_returns and need <= travel.plan and travel.progress(drv.sample) > 0.0:
                    _return_to_start(drv, k, sign, travel, settings, drive)
                    returns += 1
                elif len(spools) >= 3:
                    break
        rows = step(u_step)
        if rows is None:  # cut short: no steady window
            drv.hold(_STOP_S)
            if not retried and returns < settings.max_returns and travel.progress(drv.sample) > 0.1 * travel.plan:
                _return_to_start(drv, k, sign, travel, settings, drive)
                returns, retried = returns + 1, True
                continue
            break
        retried = False
        spools.append(u_step)
        speeds.append(window_speed(rows))
        p_ins.append(float(np.mean([(r.p1 if sign > 0 else r.p2)[k] for r in rows])))
        p_outs.append(float(np.mean([(r.p2 if sign > 0 else r.p1)[k] for r in rows])))
        supplies.append(float(np.mean([r.extra.get("supply_pressure_pa", hyd.supply_pressure) for r in rows])))
        i += 1
    drv.hold(settings.settle_s)
    if len(spools) < 3:
        raise drv.abort(
            f"{len(spools)} steps fitted the travel budget ({travel.budget:.4g} {travel.unit}); three or more are needed"
        )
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
        name, direction, threshold, u0, u0_std, qn, qn_std, tuple(spools), tuple(speeds), tuple(p_ins),
        travel.excursion, returns,
    )


def _return_to_start(
    drv: Driver, k: int, sign: int, travel: _Travel, settings: CommissionSettings,
    drive: Callable[[float, int], SensorSample],
) -> None:
    """Drive actuator ``k`` back toward the test's start with the opposite spool, then rest.

    A ramp (twice the threshold search's rate, from half the nominal overlap of the other side)
    until the actuator moves back, then that spool plus 0.02, held until the actuator's stopping
    distance at its speed reaches the start.

    Raises:
        CommissioningError: It does not move back, or the test leaves its bounds.
    """
    dt = drv.plant.control_period
    valve = drv.guard.boom.hydraulics.actuators[k].valve  # the nominal: the plant's truth is unknown
    other = valve.overlap_retract if sign > 0 else valve.overlap_extend
    s = wait_rest(drv, settings)
    rate = 2.0 * settings.ramp_rate
    u0 = 0.5 * other
    p_start = travel.progress(s)
    t, moving, u = 0.0, False, u0
    history = [p_start]
    t_max = (settings.ramp_max - u0) / rate + 10.0 * settings.step_max_s
    while True:
        if not moving:
            u = min(u0 + rate * t, settings.ramp_max)
        s = drive(u, -sign)
        t += dt
        p = travel.progress(s)
        history.append(p)
        v = (history[-1] - history[max(0, len(history) - 1 - _SPEED_SAMPLES)]) / (min(len(history) - 1, _SPEED_SAMPLES) * dt)
        if not moving and p_start - p > settings.detect_rad:
            moving, u = True, min(u + 0.02, settings.ramp_max)
        if p + min(v, 0.0) * _STOP_S <= 0.0:
            break
        if t > t_max:
            raise drv.abort(f"{drv.boom.actuator_names[k]} did not return to the test's start")
    wait_rest(drv, settings)
