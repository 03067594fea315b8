"""The oil's heat balance, the pump line's pressure and the hammer circuit's pressure.

Signals a real boom's analog node reports besides the chamber pressures, modelled from the
simulator's own state (never a constant that only looks measured):

* the oil temperature ``T`` (K), one lumped tank of oil of heat capacity ``C = V rho c_p``::

      C dT/dt = P_loss - G (T - T_ambient),   G = G_tank + G_cooler

  with the losses ``P_loss`` (W) the pump's shaft power less the mechanical power the pistons
  deliver and the hammer's blow power: every watt the pump puts into the oil that does not leave
  as work is throttled to heat (relief valve, metering edges, leakage; a lowering load's energy
  too). Over a control period ``P_loss`` is held, so the step is the exact first-order response
  ``T_inf + (T - T_inf) exp(-G dt / C)``, ``T_inf = T_ambient + P_loss / G``.
* the pump line's pressure (Pa): the relief setting while the pump's flow covers the demand (the
  surplus flows over the relief), lower when the valves ask for more than the pump gives
  (:meth:`~breaker.plants.sim.circuit.Circuit` scales every supply edge by ``s = Q_p / Q_demand``;
  a turbulent edge then sees ``s^2`` of its pressure drop, so the line stands at
  ``p_s - (1 - s^2) dp_mean``, ``dp_mean`` the flow-weighted drop of the supply edges).
* the hammer circuit's inlet pressure (Pa): while the hammer runs, its operating pressure
  (limited by the pump line) pulsing at the blow frequency; the tank pressure when it is off.

The parameters come from the URDF's ``<breaker:thermal .../>`` (optional; every attribute has a
documented default, ``urdf/README.md``, "Oil temperature and hammer circuit").
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from breaker.errors import InvalidParameter, ModelError, require_number
from breaker.model import Boom
from breaker.model.description import BoomDescription
from breaker.model.hydraulics import Hydraulics

#: Tank volume by default: this many seconds of pump flow (mobile machines: 1 to 2 minutes).
DEFAULT_TANK_SECONDS = 90.0
#: Heat transfer coefficient of a steel tank's wall to still air (W/(m^2 K)).
DEFAULT_TANK_TRANSFER = 15.0
#: A default cooler takes the pump's whole hydraulic power at this temperature over ambient (K).
DEFAULT_COOLER_RISE = 40.0

_ATTRIBUTES = (
    "oil_volume", "oil_density", "oil_specific_heat", "tank_conductance", "cooler_conductance",
    "ambient_temperature", "initial_temperature", "pump_efficiency", "hammer_pressure",
    "hammer_flow", "hammer_efficiency", "hammer_ripple",
)


@dataclass(frozen=True)
class ThermalParams:
    """The oil's heat balance and the hammer circuit.

    Attributes:
        oil_volume: Oil in the tank and lines (m^3).
        oil_density: Oil density (kg/m^3).
        oil_specific_heat: Oil specific heat capacity (J/(kg K)).
        tank_conductance: Heat the tank's surface passes to the air per kelvin over ambient (W/K).
        cooler_conductance: Heat the oil cooler takes per kelvin over ambient (W/K).
        ambient_temperature: Air temperature (K).
        initial_temperature: Oil temperature at the simulation's start (K).
        pump_efficiency: Overall pump efficiency in (0, 1]: its shaft power is the hydraulic
            power divided by it, the difference heats the oil.
        hammer_pressure: The hammer's operating (inlet) pressure while it runs (Pa).
        hammer_flow: The hammer's oil flow while it runs (m^3/s).
        hammer_efficiency: Fraction of the hammer's hydraulic power leaving as blow energy, in
            [0, 1] (the rest heats the oil).
        hammer_ripple: Amplitude of the inlet pressure's pulsation at the blow frequency, as a
            fraction of the operating pressure, in [0, 1).

    Raises:
        InvalidParameter: A value is not finite or out of its range.
    """

    oil_volume: float
    tank_conductance: float
    cooler_conductance: float
    hammer_pressure: float
    hammer_flow: float
    oil_density: float = 870.0
    oil_specific_heat: float = 1900.0
    ambient_temperature: float = 293.15
    initial_temperature: float = 293.15
    pump_efficiency: float = 0.9
    hammer_efficiency: float = 0.4
    hammer_ripple: float = 0.1

    def __post_init__(self) -> None:
        for name in ("oil_volume", "oil_density", "oil_specific_heat", "ambient_temperature", "initial_temperature"):
            require_number(name, getattr(self, name), lambda v: v > 0.0, "a positive finite number (SI units)")
        for name in ("tank_conductance", "cooler_conductance", "hammer_pressure", "hammer_flow"):
            require_number(name, getattr(self, name), lambda v: v >= 0.0, "a finite number >= 0 (SI units)")
        if self.tank_conductance + self.cooler_conductance <= 0.0:
            raise InvalidParameter("tank_conductance + cooler_conductance", 0.0, "> 0 W/K (the oil must lose heat)")
        if not 0.0 < self.pump_efficiency <= 1.0:
            raise InvalidParameter("pump_efficiency", self.pump_efficiency, "in (0, 1]")
        if not 0.0 <= self.hammer_efficiency <= 1.0:
            raise InvalidParameter("hammer_efficiency", self.hammer_efficiency, "in [0, 1]")
        if not 0.0 <= self.hammer_ripple < 1.0:
            raise InvalidParameter("hammer_ripple", self.hammer_ripple, "in [0, 1)")

    @property
    def heat_capacity(self) -> float:
        """``C = V rho c_p`` (J/K)."""
        return self.oil_volume * self.oil_density * self.oil_specific_heat

    @property
    def conductance(self) -> float:
        """``G = G_tank + G_cooler`` (W/K)."""
        return self.tank_conductance + self.cooler_conductance

    @property
    def time_constant(self) -> float:
        """``C / G`` (s)."""
        return self.heat_capacity / self.conductance


def read_thermal(description: BoomDescription, hydraulics: Hydraulics) -> ThermalParams:
    """The boom's ``<breaker:thermal .../>``, defaults where it or an attribute is absent.

    Defaults (``urdf/README.md``): oil volume 90 s of pump flow, a cube-shaped tank passing
    15 W/(m^2 K), a cooler sized to take the pump's hydraulic power at 40 K over ambient, 20 degC
    ambient and start, pump efficiency 0.9; the hammer at 0.75 of the supply pressure taking half
    the pump flow, 0.4 of its power as blows, 10 % pulsation.

    Raises:
        ModelError: More than one element, an unknown attribute, or a value that is not a
            number or out of range (names the element and the value).
    """
    elements = description.extension.get("thermal", ())
    where = "breaker:thermal"
    if len(elements) > 1:
        raise ModelError(where, len(elements), "at most one <breaker:thermal .../>", description.path)
    given = dict(elements[0]) if elements else {}
    unknown = sorted(set(given) - set(_ATTRIBUTES))
    if unknown:
        raise ModelError(where, unknown[0], f"unknown attribute; allowed: {', '.join(_ATTRIBUTES)}", description.path)
    values: dict[str, float] = {}
    for k, text in given.items():
        try:
            values[k] = float(text)
        except ValueError:
            raise ModelError(f"{where} {k}", text, "a number (SI units)", description.path) from None
    ps, qp = float(hydraulics.supply_pressure), float(hydraulics.pump_flow)
    volume = values.get("oil_volume", DEFAULT_TANK_SECONDS * qp)
    ambient = values.get("ambient_temperature", 293.15)
    values.setdefault("oil_volume", volume)
    values.setdefault("tank_conductance", DEFAULT_TANK_TRANSFER * 6.0 * volume ** (2.0 / 3.0))
    values.setdefault("cooler_conductance", ps * qp / DEFAULT_COOLER_RISE)
    values.setdefault("initial_temperature", ambient)
    values.setdefault("hammer_pressure", 0.75 * ps)
    values.setdefault("hammer_flow", 0.5 * qp)
    try:
        return ThermalParams(**values)
    except InvalidParameter as err:
        raise ModelError(where, err.value, str(err), description.path) from None


def step_temperature(t: float, dt: float, power: float, params: ThermalParams) -> float:
    """The oil temperature after ``dt`` (s) of constant losses ``power`` (W) from ``t`` (K):
    the exact first-order response."""
    g = params.conductance
    t_inf = params.ambient_temperature + power / g
    return t_inf + (t - t_inf) * math.exp(-dt * g / params.heat_capacity)


def line_pressure(supply: float, pump_flow: float, demand: float, weighted_drop: float) -> float:
    """The pump line's pressure (Pa).

    Args:
        supply: The relief setting the line stands at with flow to spare (Pa).
        pump_flow: The pump's flow (m^3/s).
        demand: Flow the supply edges would pass at ``supply`` (m^3/s).
        weighted_drop: Sum over those edges of flow times pressure drop (m^3/s Pa).
    """
    if demand <= pump_flow or demand <= 0.0:
        return supply
    s = pump_flow / demand
    return supply - (1.0 - s * s) * weighted_drop / demand


class OilThermal:
    """The oil temperature, pump line and hammer circuit of one simulated boom.

    Args:
        boom: The boom (piston areas).
        hydraulics: Its hydraulics (supply, tank, pump flow, hammer's blow frequency).
        params: The heat balance; the boom's ``<breaker:thermal>`` when None.

    Attributes:
        temperature: Oil temperature now (K).
        supply_pressure: The pump line's pressure at the last step (Pa).
        losses: The heat losses of the last step (W).
    """

    def __init__(self, boom: Boom, hydraulics: Hydraulics, params: ThermalParams | None = None):
        self.params = params if params is not None else read_thermal(boom.description, hydraulics)
        self._ps = float(min(hydraulics.supply_pressure, hydraulics.relief_pressure))
        self._pt = float(hydraulics.tank_pressure)
        self._qp = float(hydraulics.pump_flow)
        self._blow_w = 2.0 * math.pi * float(hydraulics.hammer.blow_frequency)
        self._a1 = np.array(boom.area_1, dtype=float)
        self._a2 = np.array(boom.area_2, dtype=float)
        self.temperature = self.params.initial_temperature
        self.supply_pressure = self._ps
        self.losses = 0.0

    def hammer_pressure(self, t: float, on: bool) -> float:
        """The hammer inlet's pressure at time ``t`` (s) (Pa)."""
        if not on:
            return self._pt
        p = min(self.params.hammer_pressure, self.supply_pressure)
        return p * (1.0 + self.params.hammer_ripple * math.sin(self._blow_w * t))

    def power_losses(self, p: np.ndarray, stroke_rates: np.ndarray, hammer_on: bool) -> float:
        """Heat put into the oil (W): pump shaft power less piston and blow power.

        Args:
            p: Chamber pressures (Pa), A chambers then B.
            stroke_rates: Stroke rates (m/s; rad/s for motors).
            hammer_on: Whether the hammer runs.
        """
        m = self._a1.size
        return self._losses(float(np.dot(self._a1 * p[:m] - self._a2 * p[m:], stroke_rates)), hammer_on)

    def _losses(self, mech: float, hammer_on: bool) -> float:
        """:meth:`power_losses` from the piston power ``mech`` (W)."""
        prm = self.params
        shaft = self.supply_pressure * self._qp / prm.pump_efficiency
        blow = 0.0
        if hammer_on:
            blow = prm.hammer_efficiency * min(prm.hammer_pressure, self.supply_pressure) * prm.hammer_flow
        return shaft - mech - blow

    def advance(
        self, dt: float, p: np.ndarray, stroke_rates: np.ndarray, hammer_on: bool,
        demand: float = 0.0, weighted_drop: float = 0.0,
    ) -> None:
        """One period ``dt`` (s) at the end state of the period (losses held over it).

        Args:
            dt: The period (s).
            p: Chamber pressures (Pa), A chambers then B.
            stroke_rates: Stroke rates (m/s; rad/s).
            hammer_on: Whether the hammer runs.
            demand: Flow the supply edges ask at the relief setting (m^3/s) (the circuit's).
            weighted_drop: Their flow-weighted pressure drop sum (m^3/s Pa).
        """
        self.supply_pressure = line_pressure(self._ps, self._qp, demand, weighted_drop)
        self.losses = self.power_losses(p, stroke_rates, hammer_on)
        self.temperature = step_temperature(self.temperature, dt, self.losses, self.params)

    def advance_power(
        self, dt: float, piston_power: float, hammer_on: bool, demand: float = 0.0, weighted_drop: float = 0.0
    ) -> None:
        """:meth:`advance` given the pistons' power ``sum(f * stroke rate)`` (W) in place of the
        pressures and stroke rates (the simulator's compiled path computes it)."""
        self.supply_pressure = line_pressure(self._ps, self._qp, demand, weighted_drop)
        self.losses = self._losses(piston_power, hammer_on)
        self.temperature = step_temperature(self.temperature, dt, self.losses, self.params)
