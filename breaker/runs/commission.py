"""``breaker commission``: the guided, bounded experiment a service engineer runs before automation.

On any plant (the simulator of a perturbed or real-plant URDF, or the machine over CAN), from a
safe start pose (:func:`check_start_pose`), in this order:

1. rest: valves neutral, the pressures' means and noise, nothing moves
   (:func:`~breaker.runs.commission_steps.measure_rest`);
2. per valve and direction, overlap and flow gain by a spool ramp and spool steps
   (:func:`~breaker.runs.commission_steps.valve_test`);
2b. per actuator, the oil columns' stiffness by a spool pulse out and back, the valve then shut:
   the effective bulk modulus (oil, air, hoses) the catch after a break and the gains use
   (:mod:`breaker.runs.commission_stiffness`);
3. gravity, friction and the pressure sensor offsets by the identification of ``breaker
   identify`` (:mod:`breaker.identification`) on an excitation run closed loop on the model
   calibrated so far. A pressure sensor offset is separable only where the load is known: at rest
   with the valves shut the chamber pressures hold whatever the trapped oil, static friction and
   the (unknown) masses make of them, so the offsets are identified as one constant force per
   actuator (``o_1 A_1 - o_2 A_2``, what the force estimate sees) together with the gravity
   parameters over the excitation's many postures, where the gravity load is pose-dependent and
   the offset is not. The rest pressures then check the result: measured force minus offset
   minus identified gravity is what static friction holds.

Each value is checked against physics and a plausible band around the nominal
(:class:`~breaker.errors.ImplausibleValue` names the value and its bound); any sample out of its
bounds puts the valves neutral and raises :class:`~breaker.errors.CommissioningError`. The
result writes a calibrated URDF (:mod:`breaker.runs.commission_report`).
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from breaker.errors import CommissioningError, ImplausibleValue, UnsafeStartPose
from breaker.identification import IdentificationResult, identify, prepare
from breaker.identification.estimate import base_friction_guess
from breaker.identification.excitation import ExcitationLimits, FourierTrajectory, design_excitation
from breaker.identification.experiment import ExcitationController
from breaker.identification.log import ExperimentLog
from breaker.model import Boom
from breaker.plants.loop import StopReason, run_loop
from breaker.plants.plant import Plant
from breaker.plants.sim import SimConfig
from breaker.runs.commission_steps import (
    CommissionSettings,
    Driver,
    Guard,
    RestMeasurement,
    measure_rest,
)
from breaker.runs.commission_stiffness import StiffnessResult, StiffnessSettings, stiffness_test
from breaker.runs.commission_valve import ValveMeasurement, valve_test
from breaker.signals import Command, SensorSample

__all__ = [
    "CommissionResult",
    "CommissionSettings",
    "SensedPlant",
    "SensorCorrection",
    "check_start_pose",
    "commission",
    "commission_simulated",
    "start_pose",
]


def check_start_pose(boom: Boom, q: np.ndarray, settings: CommissionSettings, grid_top_z_m: float) -> None:
    """Refuse a start pose too near a joint or stroke limit, or the tool too near the grid.

    Raises:
        UnsafeStartPose: The first joint (or stroke, or the tool height) outside its allowed range.
    """
    q = np.asarray(q, float)
    f = settings.start_margin
    lo, hi = np.asarray(boom.q_lower), np.asarray(boom.q_upper)
    for j, name in enumerate(boom.joint_names):
        a, b = lo[j] + f * (hi[j] - lo[j]), hi[j] - f * (hi[j] - lo[j])
        if not a <= q[j] <= b:
            raise UnsafeStartPose(name, q[j], a, b)
    c = boom.strokes(q)
    clo, chi = np.asarray(boom.c_lower), np.asarray(boom.c_upper)
    for k, name in enumerate(boom.actuator_names):
        a, b = clo[k] + f * (chi[k] - clo[k]), chi[k] - f * (chi[k] - clo[k])
        if not a <= c[k] <= b:
            raise UnsafeStartPose(name, c[k], a, b, what="stroke of")
    z = float(boom.tool_position(q)[2])
    low = grid_top_z_m + settings.start_clearance_m
    if z < low:
        raise UnsafeStartPose("tool tip height", z, low, float("inf"), what="the")


@dataclass(frozen=True)
class SensorCorrection:
    """Pressure sensor offsets to subtract from each sample (the commissioning's calibration).

    Attributes:
        p1_offset: Per actuator, subtracted from the piston-side pressure (Pa).
        p2_offset: Per actuator, subtracted from the rod-side pressure (Pa).
    """

    p1_offset: np.ndarray
    p2_offset: np.ndarray

    def __call__(self, sample: SensorSample) -> SensorSample:
        """The corrected sample."""
        return replace(sample, p1=np.asarray(sample.p1) - self.p1_offset, p2=np.asarray(sample.p2) - self.p2_offset)


@dataclass(frozen=True)
class CommissionResult:
    """Everything commissioning measured, with the model it started from.

    Attributes:
        nominal: The boom as its URDF said before commissioning.
        calibrated_valves: The nominal URDF with the measured valves and the measured effective
            bulk modulus (the excitation's model).
        rest: The rest measurement.
        valves: Every valve side measured, actuator order, extend then retract.
        identification: The identification result (bodies, friction, force offsets).
        force_offset_std: Standard deviation of each identified force offset (N; N m).
        rest_friction: Per actuator, the rest force minus offset minus identified gravity
            force: what static friction (and trapped oil) holds at rest (N; N m).
        stiffness: The oil-column test (None: not run).
    """

    nominal: Boom
    calibrated_valves: Boom
    rest: RestMeasurement
    valves: tuple[ValveMeasurement, ...]
    identification: IdentificationResult
    force_offset_std: np.ndarray
    rest_friction: np.ndarray
    stiffness: StiffnessResult | None = None

    @property
    def force_offset(self) -> np.ndarray:
        """Identified constant force per actuator taken for pressure sensor offsets (N; N m)."""
        return np.array([f.offset for f in self.identification.friction])

    def sensor_correction(self) -> SensorCorrection:
        """The offsets as a sample correction: the force offset, attributed to the piston side."""
        a1 = np.asarray(self.nominal.area_1, float)
        return SensorCorrection(self.force_offset / a1, np.zeros_like(a1))

    def valve(self, actuator: str, direction: str) -> ValveMeasurement:
        """The measurement of one valve side."""
        for v in self.valves:
            if v.actuator == actuator and v.direction == direction:
                return v
        raise CommissioningError("result", f"no measurement of {actuator} {direction}")


@functools.cache
def _excitation(xml: str, settings: CommissionSettings) -> FourierTrajectory:
    """The excitation of a boom geometry (cached: the same for every run of a campaign)."""
    boom = Boom.from_xml(xml)
    limits = ExcitationLimits(
        velocity_fraction=settings.excitation_velocity_fraction, joint_margin=settings.excitation_joint_margin_rad,
        stroke_margin=0.03, clearance=settings.excitation_clearance_m,
    )
    return design_excitation(
        boom, period=settings.excitation_period_s, harmonics=5, points=40, maxiter=0, limits=limits
    ).trajectory


def first_side(boom: Boom, q: np.ndarray, k: int, settings: CommissionSettings) -> int:
    """Which side of valve ``k`` to test first (+1 extend, -1 retract); the second travels back.

    The side that lifts the tool away from the grid, where its stroke has the room a test may
    use; else (or for a joint that does not move the tool up or down) the side with more room.
    """
    c = boom.strokes(q)[k]
    room_up, room_down = boom.c_upper[k] - c, c - boom.c_lower[k]
    by_room = 1 if room_up >= room_down else -1
    j = boom.joint_names.index(boom.actuators[k].joint)
    dq = np.zeros(boom.nq)
    dq[j] = 1e-4
    dz = float(boom.tool_position(q + dq)[2] - boom.tool_position(q - dq)[2]) / 2e-4  # m/rad
    dc = float(boom.state(q).J_c[k, j])
    if abs(dz) < 0.05 or dc == 0.0:
        return by_room
    lifting = 1 if dz / dc > 0.0 else -1
    need = settings.max_excursion * (boom.c_upper[k] - boom.c_lower[k])
    return lifting if (room_up if lifting > 0 else room_down) >= need else by_room


def start_pose(boom: Boom, settings: CommissionSettings | None = None) -> np.ndarray:
    """A safe start pose for ``boom``: where the identification excitation starts, far from the
    limits (joint angles, rad). On the simulator commissioning starts here; on the machine the
    operator brings the boom to it, or to any pose :func:`check_start_pose` accepts."""
    out: np.ndarray = _excitation(boom.description.xml, settings or CommissionSettings()).position(np.array([0.0]))[0]
    return out


def _check(name: str, value: float, lower: float, upper: float) -> None:
    if not (np.isfinite(value) and lower <= value <= upper):
        raise ImplausibleValue(name, value, lower, upper)


def check_valve(nominal: Boom, m: ValveMeasurement, settings: CommissionSettings) -> None:
    """Refuse a measured valve side outside physics or the plausible band around the nominal.

    Raises:
        ImplausibleValue: The overlap or the flow gain (named, with the bound).
    """
    v = nominal.hydraulics.actuator(m.actuator).valve
    ov_nom = v.overlap_extend if m.direction == "extend" else v.overlap_retract
    band = settings.overlap_band
    _check(f"{m.actuator} overlap_{m.direction}", m.overlap, max(0.0, ov_nom - band), min(0.95, ov_nom + band))
    r = settings.flow_ratio
    _check(f"{m.actuator} flow ({m.direction}, m^3/s)", m.flow, v.nominal_flow / r, v.nominal_flow * r)


def with_valves(nominal: Boom, valves: tuple[ValveMeasurement, ...]) -> Boom:
    """The nominal boom with the measured valves (URDF text edited, comments kept)."""
    from breaker.runs.commission_report import valves_urdf

    calibrated = Boom.from_xml(valves_urdf(nominal.description.xml, valves))
    # the nominal file's place: files it names relative to itself (the CAN database) resolve
    return Boom(replace(calibrated.description, path=nominal.description.path))


def with_modulus(boom: Boom, modulus: float) -> Boom:
    """``boom`` with ``bulk_modulus`` (Pa) written into its ``<breaker:hydraulics>``."""
    from breaker.runs.commission_report import modulus_urdf

    calibrated = Boom.from_xml(modulus_urdf(boom.description.xml, modulus))
    return Boom(replace(calibrated.description, path=boom.description.path))


def commission(
    plant: Plant,
    nominal: Boom,
    grid_top_z_m: float,
    settings: CommissionSettings | None = None,
    progress: Callable[[str], None] | None = None,
    stiffness_settings: StiffnessSettings | None = None,
) -> CommissionResult:
    """Run the whole commissioning on ``plant``; the valves are neutral afterwards, however it ends.

    Args:
        plant: The simulator or the machine, the boom standing still in its start pose.
        nominal: The boom's URDF as it stands (the model commissioning corrects).
        grid_top_z_m: Height of the grid top in the base frame (m), from the site.
        settings: The bounds and durations.
        progress: Called with the name of each step as it starts.
        stiffness_settings: The oil-column test's bounds.

    Raises:
        UnsafeStartPose: The boom is not in a safe start pose.
        CommissioningError: A step left its bounds (the valves are then neutral).
        ImplausibleValue: A measured value is outside physics or its plausible band.
    """
    settings = settings or CommissionSettings()
    say = progress or (lambda _: None)
    guard = Guard(nominal, settings, grid_top_z_m)
    first = plant.read()
    check_start_pose(nominal, np.asarray(first.q, float), settings, grid_top_z_m)
    drv = Driver(plant, guard, nominal)
    try:
        say("rest")
        rest = measure_rest(drv, settings)
        valves: list[ValveMeasurement] = []
        sides: list[int] = []
        for k, name in enumerate(nominal.actuator_names):
            side = first_side(nominal, np.asarray(drv.sample.q, float), k, settings)
            sides.append(side)
            for sign in (side, -side):
                say(f"valve {name} {'extend' if sign > 0 else 'retract'}")
                m = valve_test(drv, k, sign, settings)
                check_valve(nominal, m, settings)
                valves.append(m)
        valves.sort(key=lambda m: (nominal.actuator_names.index(m.actuator), m.direction != "extend"))
        calibrated = with_valves(nominal, tuple(valves))
        say("oil columns")
        overlaps = tuple((valves[2 * k].overlap, valves[2 * k + 1].overlap) for k in range(len(nominal.actuators)))
        stiffness = stiffness_test(drv, calibrated, tuple(sides), overlaps, stiffness_settings)
        if stiffness.identified:
            calibrated = with_modulus(calibrated, stiffness.modulus)
        say("excitation")
        log = _run_excitation(drv, calibrated, settings)
    finally:
        if not plant.closed:
            plant.write(Command.neutral(len(nominal.actuators)))
    say("identification")
    result = identify(calibrated, prepare(calibrated, log), offsets=True)
    f_std = base_friction_guess(result.base, result.beta_std)
    per = result.base.layout.per_actuator
    offset_std = np.array([f_std[per * k + per - 1] for k in range(len(nominal.actuators))])
    _check_identified(nominal, result, settings)
    q_rest = rest.q
    jc = nominal.state(q_rest).J_c
    g_force = np.linalg.lstsq(jc.T, result.gravity(nominal, q_rest), rcond=None)[0]
    f_rest = nominal.piston_forces(rest.p1[None, :], rest.p2[None, :])[0]
    offsets = np.array([f.offset for f in result.friction])
    return CommissionResult(
        nominal, calibrated, rest, tuple(valves), result, offset_std, f_rest - offsets - g_force, stiffness
    )


class SensedPlant(Plant):
    """A plant seen through a sensor model (a campaign's offsets and delay): what commissioning
    on a campaign's drawn plant reads, as the controller will.

    Args:
        inner: The plant.
        sensor_filter: Applied to every sample read.
    """

    def __init__(self, inner: Plant, sensor_filter: Callable[[SensorSample], SensorSample]):
        super().__init__(inner.boom, inner.control_period)
        self.inner = inner
        self.sensor_filter = sensor_filter

    def _read(self) -> SensorSample:
        return self.sensor_filter(self.inner.read())

    def _write(self, command: Command) -> None:
        self.inner.write(command)

    def _advance(self) -> None:
        self.inner.advance()

    def _close(self) -> None:
        self.inner.close()


def commission_simulated(
    nominal: Boom,
    plant_boom: Boom,
    grid_top_z_m: float,
    sim_config: SimConfig | None = None,
    sensor_filter: Callable[[SensorSample], SensorSample] | None = None,
    seed: int = 0,
    settings: CommissionSettings | None = None,
) -> CommissionResult:
    """Commission the simulator of ``plant_boom`` from :func:`start_pose` (a campaign's hook).

    Raises:
        CommissioningError: As :func:`commission`.
    """
    from breaker.plants.sim import Simulator

    settings = settings or CommissionSettings()
    cfg = replace(sim_config or SimConfig(), grid_top_z=grid_top_z_m)
    sim = Simulator(plant_boom, cfg, q0=start_pose(nominal, settings), seed=seed)
    plant: Plant = sim if sensor_filter is None else SensedPlant(sim, sensor_filter)
    with plant:
        return commission(plant, nominal, grid_top_z_m, settings)


def _run_excitation(drv: Driver, calibrated: Boom, settings: CommissionSettings) -> ExperimentLog:
    drv.step_name = "excitation"
    plant = drv.plant
    traj = _excitation(calibrated.description.xml, settings)
    ctrl = ExcitationController(calibrated, traj, settings.excitation_periods, lead_in=6.0, dt=plant.control_period)
    why: list[str] = []

    def stop(sample: SensorSample) -> bool:
        v = drv.guard.violation(sample)
        if v is not None:
            why.append(v)
        return v is not None

    cycles = round((ctrl.duration + 1.0) / plant.control_period)
    result = run_loop(plant, ctrl, cycles, stop=stop, safe_at_end=True)
    if result.error is not None:
        raise drv.abort(f"{type(result.error).__name__}: {result.error}")
    if result.stop is StopReason.PREDICATE:
        raise drv.abort(why[0] if why else "stopped")
    return ExperimentLog.from_samples(result.samples, calibrated.name)


def _check_identified(nominal: Boom, result: IdentificationResult, settings: CommissionSettings) -> None:
    """Refuse identified masses, friction or offsets outside physics or their plausible band.

    Raises:
        ImplausibleValue: The first value out of bounds (named, with the bound).
    """
    model = nominal.model
    r = settings.mass_ratio
    for body in result.bodies:
        m_nom = float(model.inertias[model.getJointId(body.joint)].mass)
        _check(f"mass of the body of joint '{body.joint}' (kg)", body.mass, m_nom / r, m_nom * r)
    for k, f in enumerate(result.friction):
        _check(f"{f.actuator} coulomb friction", f.coulomb, 0.0, float("inf"))
        _check(f"{f.actuator} viscous friction", f.viscous, 0.0, float("inf"))
        bound = settings.max_offset_pa * float(nominal.area_1[k])
        _check(f"{f.actuator} force offset (N; N m)", f.offset, -bound, bound)
