"""The hydraulic parameters of a boom: validated, frozen dataclasses (SI units).

:func:`breaker.model.hydraulics.read_hydraulics` builds them from a URDF's ``breaker:``
extension (documented there and in ``urdf/README.md``, section "Hydraulics"). For a cylinder,
friction is a force (N) against the stroke velocity (m/s); for a motor it is a torque on the
motor shaft (N m) against the shaft speed (rad/s), the motor's "stroke" being its shaft angle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

from breaker.errors import ModelError

if TYPE_CHECKING:
    from breaker.model.description import BoomDescription


@dataclass(frozen=True)
class ValveParams:
    """One proportional 4/3 valve section (closed centre, positive overlap).

    Attributes:
        nominal_flow: Flow through one fully open metering edge at ``nominal_pressure_drop``
            (m^3/s).
        nominal_pressure_drop: Pressure drop across one edge at which ``nominal_flow`` is rated
            (Pa).
        overlap_extend: Positive overlap for positive spool (extend / joint positive), a
            fraction of full spool travel in [0, 1).
        overlap_retract: Positive overlap for negative spool, a fraction in [0, 1).
        bandwidth: Natural frequency of the second-order spool dynamics (rad/s).
        damping: Damping ratio of the spool dynamics.
        flow_gain_extend: Flow gain of the positive spool side relative to ``nominal_flow``
            (the metering notches of the two sides are cut separately and differ).
        flow_gain_retract: Same for the negative side.
        notch_extend: Width of the metering notch on the positive side (fraction of spool
            travel): beyond the overlap the flow area first grows quadratically over this
            width, then linearly (value and slope continuous), full opening unchanged.
        notch_retract: Same for the negative side.
    """

    nominal_flow: float
    nominal_pressure_drop: float
    overlap_extend: float
    overlap_retract: float
    bandwidth: float
    damping: float
    flow_gain_extend: float = 1.0
    flow_gain_retract: float = 1.0
    notch_extend: float = 0.0
    notch_retract: float = 0.0

    def __post_init__(self) -> None:
        _positive("breaker:valve", "nominal_flow", self.nominal_flow)
        _positive("breaker:valve", "nominal_pressure_drop", self.nominal_pressure_drop)
        _positive("breaker:valve", "bandwidth", self.bandwidth)
        _positive("breaker:valve", "damping", self.damping)
        for name in ("overlap_extend", "overlap_retract"):
            value = getattr(self, name)
            if not 0.0 <= value < 1.0:
                raise ModelError(
                    "breaker:valve", value, f"{name} must lie in [0, 1) (fraction of spool travel)"
                )
        _positive("breaker:valve", "flow_gain_extend", self.flow_gain_extend)
        _positive("breaker:valve", "flow_gain_retract", self.flow_gain_retract)
        for name, overlap in (("notch_extend", self.overlap_extend), ("notch_retract", self.overlap_retract)):
            value = getattr(self, name)
            if not (math.isfinite(value) and 0.0 <= value < 1.0 - overlap):
                raise ModelError(
                    "breaker:valve", value, f"{name} must lie in [0, 1 - overlap) = [0, {1.0 - overlap:g})"
                )

    @property
    def flow_coefficient(self) -> float:
        """K_v = Q_n / sqrt(dp_n) of one fully open edge (m^3/(s Pa^0.5))."""
        return self.nominal_flow / math.sqrt(self.nominal_pressure_drop)

    def opening(self, spool: float) -> float:
        """Signed effective opening in [-1, 1] for a spool position in [-1, 1] (0 inside the overlap).

        The flow area beyond the overlap ``d = |spool| - overlap``: ``d^2 / (2 w)`` over the
        notch width ``w``, then ``d - w / 2``, normalised to 1 at full travel (linear when
        ``w = 0``). The per-direction flow gains are not included (:meth:`flow_gain`).
        """
        if spool > self.overlap_extend:
            return _notched(spool - self.overlap_extend, self.notch_extend, self.overlap_extend)
        if spool < -self.overlap_retract:
            return -_notched(-spool - self.overlap_retract, self.notch_retract, self.overlap_retract)
        return 0.0

    def flow_gain(self, spool: float) -> float:
        """The flow gain of the side ``spool`` opens (:attr:`flow_gain_extend` for spool >= 0)."""
        return self.flow_gain_extend if spool >= 0.0 else self.flow_gain_retract


def _notched(d: float, w: float, overlap: float) -> float:
    """Opening for a spool ``d`` past the overlap with a notch of width ``w`` (fractions of travel)."""
    area = d * d / (2.0 * w) if d < w else d - 0.5 * w
    return area / (1.0 - overlap - 0.5 * w)


@dataclass(frozen=True)
class ChamberParams:
    """The two chambers (ports) of an actuator.

    Attributes:
        dead_volume_a: Volume of the piston-side (port A) chamber at its smallest, hoses
            included (m^3). For a motor, the whole (constant) volume on port A.
        dead_volume_b: Same for the rod side (port B) (m^3).
        leakage: Internal leakage coefficient from A to B (m^3/(s Pa)).
    """

    dead_volume_a: float
    dead_volume_b: float
    leakage: float

    def __post_init__(self) -> None:
        _positive("breaker:chambers", "dead_volume_a", self.dead_volume_a)
        _positive("breaker:chambers", "dead_volume_b", self.dead_volume_b)
        _non_negative("breaker:chambers", "leakage", self.leakage)


@dataclass(frozen=True)
class HoseParams:
    """The hoses between a valve section and its actuator: extra oil volume and wall compliance.

    A hose's wall expands with pressure; in series with the oil's own compressibility this
    lowers the effective bulk modulus of the line (Merritt, *Hydraulic Control Systems*, 1967,
    sec. 2.3: ``1 / B_e = 1 / B_oil + (V_h / V_t) / B_h``). Each chamber then has the
    capacitance ``C = V / B_oil + V_h / B_h`` (m^3/Pa) with ``V`` its whole oil volume, hose
    oil included.

    Attributes:
        volume_a: Oil volume of the port-A hose (m^3), added to the chamber's.
        volume_b: Same for port B (m^3).
        bulk_modulus: Effective bulk modulus of the hose wall's expansion,
            ``B_h = V_h dp / dV`` (Pa).
    """

    volume_a: float
    volume_b: float
    bulk_modulus: float

    def __post_init__(self) -> None:
        _non_negative("breaker:hose", "volume_a", self.volume_a)
        _non_negative("breaker:hose", "volume_b", self.volume_b)
        _positive("breaker:hose", "bulk_modulus", self.bulk_modulus)

    @property
    def compliance_a(self) -> float:
        """The port-A hose wall's capacitance ``V_h / B_h`` (m^3/Pa)."""
        return self.volume_a / self.bulk_modulus

    @property
    def compliance_b(self) -> float:
        """The port-B hose wall's capacitance (m^3/Pa)."""
        return self.volume_b / self.bulk_modulus


@dataclass(frozen=True)
class FrictionParams:
    """Seal friction with a Stribeck curve, smooth at zero velocity.

    ``F(v) = (F_c + (F_s - F_c) exp(-(v / v_s)^2)) tanh(v / v_eps) + b v`` opposing the
    motion. Units: N and m/s for cylinders, N m and rad/s of the motor shaft for motors.

    Attributes:
        coulomb: Coulomb (sliding) friction F_c.
        static: Static (breakaway) friction F_s >= F_c.
        stribeck_velocity: Stribeck velocity v_s.
        viscous: Viscous coefficient b.
        smoothing_velocity: Velocity v_eps of the tanh smoothing at zero.
    """

    coulomb: float
    static: float
    stribeck_velocity: float
    viscous: float
    smoothing_velocity: float

    def __post_init__(self) -> None:
        _non_negative("breaker:friction", "coulomb", self.coulomb)
        _non_negative("breaker:friction", "static", self.static)
        _positive("breaker:friction", "stribeck_velocity", self.stribeck_velocity)
        _non_negative("breaker:friction", "viscous", self.viscous)
        _positive("breaker:friction", "smoothing_velocity", self.smoothing_velocity)
        if self.static < self.coulomb:
            raise ModelError(
                "breaker:friction",
                (self.coulomb, self.static),
                "static friction must be >= coulomb friction",
            )

    def force(self, velocity: float) -> float:
        """Friction force opposing ``velocity`` (N or N m), the sign of ``velocity``."""
        c = self.coulomb + (self.static - self.coulomb) * math.exp(
            -((velocity / self.stribeck_velocity) ** 2)
        )
        return c * math.tanh(velocity / self.smoothing_velocity) + self.viscous * velocity


@dataclass(frozen=True)
class ActuatorHydraulics:
    """The hydraulic parameters of one actuator.

    Attributes:
        name: The actuator's name.
        valve: Its valve section.
        chambers: Its chambers.
        friction: Its friction.
        hose: Its hoses' volume and compliance; None for rigid lines (the chambers' dead
            volume at the oil's bulk modulus only).
        backlash: Play of a motor's gear train, measured at the joint (rad); 0 for none.
            Within it the motor turns without moving the joint.
    """

    name: str
    valve: ValveParams
    chambers: ChamberParams
    friction: FrictionParams
    hose: HoseParams | None = None
    backlash: float = 0.0

    def __post_init__(self) -> None:
        _non_negative("breaker:backlash", "angle", self.backlash)


@dataclass(frozen=True)
class HammerParams:
    """The hydraulic hammer.

    Attributes:
        blow_frequency: Blows per second while on (Hz).
        percussive_force: Amplitude of the percussive reaction on the boom along the tool axis
            (N).
        min_feed_force: Feed force (tool on rock) above which blows break rock (N).
    """

    blow_frequency: float
    percussive_force: float
    min_feed_force: float

    def __post_init__(self) -> None:
        _positive("breaker:hammer", "blow_frequency", self.blow_frequency)
        _non_negative("breaker:hammer", "percussive_force", self.percussive_force)
        _non_negative("breaker:hammer", "min_feed_force", self.min_feed_force)


@dataclass(frozen=True)
class Hydraulics:
    """The hydraulic system of a boom.

    Attributes:
        supply_pressure: Pump (supply) pressure of the boom circuit (Pa).
        tank_pressure: Tank (return) pressure (Pa).
        relief_pressure: Opening pressure of the relief / port relief valves (Pa).
        pump_flow: Largest pump flow, shared by all sections (m^3/s).
        bulk_modulus: Effective bulk modulus of oil, hoses and air (Pa).
        actuators: Per-actuator parameters, in the boom's actuator order.
        hammer: The hammer.
        command_delay: Transport delay of the command path, controller to spool set-point
            (s): bus frames, the valve electronics' cycle, the pilot stage's dead time.
        shared_valves: Groups of actuator names fed by one valve section (one spool), the
            valve's owner first; each member's ``valve`` is its share of that one valve
            (:func:`share_valve`). Empty when every actuator has its own.
    """

    supply_pressure: float
    tank_pressure: float
    relief_pressure: float
    pump_flow: float
    bulk_modulus: float
    actuators: tuple[ActuatorHydraulics, ...]
    hammer: HammerParams
    command_delay: float = 0.0
    shared_valves: tuple[tuple[str, ...], ...] = ()

    def valve_groups(self) -> tuple[tuple[int, ...], ...]:
        """:attr:`shared_valves` as actuator indices (in :attr:`actuators`' order)."""
        names = [a.name for a in self.actuators]
        return tuple(tuple(names.index(n) for n in group) for group in self.shared_valves)

    def __post_init__(self) -> None:
        for name in ("supply_pressure", "relief_pressure", "pump_flow", "bulk_modulus"):
            _positive("breaker:hydraulics", name, getattr(self, name))
        _non_negative("breaker:hydraulics", "tank_pressure", self.tank_pressure)
        _non_negative("breaker:hydraulics", "command_delay", self.command_delay)
        if not self.tank_pressure < self.supply_pressure <= self.relief_pressure:
            raise ModelError(
                "breaker:hydraulics",
                (self.tank_pressure, self.supply_pressure, self.relief_pressure),
                "pressures need tank_pressure < supply_pressure <= relief_pressure (Pa)",
            )

    def actuator(self, name: str) -> ActuatorHydraulics:
        """The parameters of the actuator called ``name``.

        Raises:
            UnknownName: No such actuator.
        """
        from breaker.errors import UnknownName

        for act in self.actuators:
            if act.name == name:
                return act
        raise UnknownName("actuator", name, [a.name for a in self.actuators])

    @classmethod
    def from_description(cls, description: BoomDescription) -> Hydraulics:
        """Read the hydraulic parameters from a boom's URDF extension.

        Raises:
            ModelError: An element or attribute is missing, not a number, or out of range; the
                message names the element and the value.
        """
        from breaker.model.hydraulics import read_hydraulics  # the reader builds on this module

        return read_hydraulics(description)


def _positive(element: str, name: str, value: float) -> None:
    if not (math.isfinite(value) and value > 0.0):
        raise ModelError(element, value, f"{name} must be a positive finite number")


def _non_negative(element: str, name: str, value: float) -> None:
    if not (math.isfinite(value) and value >= 0.0):
        raise ModelError(element, value, f"{name} must be a finite number >= 0")
