"""The bounded steps of ``breaker commission``: settings, the safety guard, rest and valve tests.

Every step drives the plant one control period at a time through :class:`Driver`, which checks
each sample against :class:`Guard` (joint and stroke limits with margins, the tool above the
grid, pressures, plant faults, the moving actuator's excursion) and, on anything implausible,
puts the valves neutral and raises :class:`~breaker.errors.CommissioningError` with the reason.

The valve test itself is :mod:`breaker.runs.commission_valve`.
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
        step_offsets: Spool steps above the threshold (fractions of travel).
        step_s: Least time each step is held (s).
        measure_s: Shortest window the steady speed is measured over (s): a step is held on until
            two consecutive windows' speeds agree within ``steady_tolerance``, the windows doubling
            while they do not (an oscillating speed averages out), while the remaining travel allows.
        step_max_s: Longest time a step is held (s).
        steady_tolerance: Relative speed difference of two windows that counts as steady.
        max_excursion: Largest excursion of one valve test from its start: a fraction of the stroke
            range of a cylinder, of the joint range of a motor (measured in its joint angle).
        travel_margin: Fraction of ``max_excursion`` a step plans to use: a hold ends, and the
            next step starts only, where the predicted travel stays within it; past
            ``max_excursion`` itself (a real overrun) the test aborts.
        max_returns: How many times a valve test may drive back to its start, with the opposite
            spool, to make room for its next step.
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
    travel_margin: float = 0.8
    max_returns: int = 3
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
        if not 0.0 < self.travel_margin < 1.0:
            raise InvalidParameter("travel_margin", self.travel_margin, "in (0, 1) (fraction of max_excursion)")
        if self.max_returns < 0:
            raise InvalidParameter("max_returns", self.max_returns, "0 or more")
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
        nominal: The boom's URDF as it stands, the only model the tests may read.
    """

    def __init__(self, plant: Plant, guard: Guard, nominal: Boom):
        self.plant = plant
        self.guard = guard
        #: the boom as its URDF states it: every test reads the model from here, never from the
        #: plant (a simulator's ``plant.boom`` is its truth, which a real machine does not have)
        self.boom = nominal
        self.n = len(nominal.actuators)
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
