"""Counterbalance (load-holding, over-centre) valves on a cylinder's loaded port.

A boom's lift and tilt cylinders carry their load on one chamber; a counterbalance valve in that
port's line holds the load when the proportional valve is closed and meters the outflow while
lowering. Flow *into* the chamber passes its check valve freely; flow *out* needs the valve
opened by its own port pressure plus the opposite line's pilot pressure times the area ratio
(Jelali and Kroll, *Hydraulic Servo-systems*, 2003, sec. 3.4; Watton, *Fundamentals of Fluid
Power Control*, 2009, sec. 6.7):

    y* = clamp((p_load + R p_pilot - p_crack) / dp_open, 0, 1)

with ``p_crack`` the spring setting, ``R`` the pilot area ratio and ``dp_open`` the pressure
rise from crack to full opening. The pilot has a damping orifice: the poppet follows ``y*``
with a first-order lag of time constant ``tau``, ``y(t) = y* + (y0 - y*) exp(-t / tau)`` for a
held target. The valve's orifice ``K_c y`` (m^3/s per sqrt(Pa)) is in series with the main
spool's meter-out edge ``K_m``: two turbulent orifices in series pass
``Q = K_m K_c / sqrt(K_m^2 + K_c^2) sqrt(dp)`` over their total drop (Merritt, 1967, sec. 3.2).

While lowering, the pilot line is the meter-in side: the valve only opens when the meter-in
edge has built up ``(p_crack - p_load) / R`` there, and it closes again when that pressure
falls, which makes lowering under load jerky with a high ratio and a slow pilot (the classic
instability of over-centre valves). Absent from the URDF: no valve, the simulator unchanged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from breaker.errors import ModelError
from breaker.model import Boom

ELEMENT = "counterbalance"
"""The URDF element's tag inside a ``<breaker:actuator>`` (``<breaker:counterbalance .../>``)."""


@dataclass(frozen=True)
class CounterbalanceParams:
    """One counterbalance valve.

    Attributes:
        port: The loaded chamber it sits on, ``"a"`` (piston side) or ``"b"`` (rod side); the
            other line is its pilot.
        pilot_ratio: Pilot area over the load-side seat area, ``R`` (1).
        crack_pressure: Spring setting ``p_crack``: ``p_load + R p_pilot`` at which it opens (Pa).
        open_pressure_rise: Rise of ``p_load + R p_pilot`` above the crack pressure at which it
            is fully open (Pa).
        flow_coefficient: Turbulent orifice coefficient fully open, ``Q = K sqrt(dp)``
            (m^3/s per sqrt(Pa)).
        time_constant: The pilot's first-order lag (s).
    """

    port: str
    pilot_ratio: float
    crack_pressure: float
    open_pressure_rise: float
    flow_coefficient: float
    time_constant: float

    def __post_init__(self) -> None:
        where = f"breaker:{ELEMENT}"
        if self.port not in ("a", "b"):
            raise ModelError(where, self.port, "port must be 'a' (piston side) or 'b' (rod side)")
        for name in ("pilot_ratio", "crack_pressure", "open_pressure_rise", "flow_coefficient", "time_constant"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0.0):
                raise ModelError(where, value, f"{name} must be a positive finite number")

    def target_opening(self, p_load: float, p_pilot: float) -> float:
        """The opening the pressures ask for, ``y*`` in [0, 1]."""
        y = (p_load + self.pilot_ratio * p_pilot - self.crack_pressure) / self.open_pressure_rise
        return 0.0 if y < 0.0 else (1.0 if y > 1.0 else y)

    def pilot_to_open(self, p_load: float) -> float:
        """The pilot pressure at which the valve cracks with ``p_load`` on its port (Pa, >= 0)."""
        return max(0.0, (self.crack_pressure - p_load) / self.pilot_ratio)


def series_coefficient(k_main: float, k_valve: float) -> float:
    """Coefficient of two turbulent orifices in series, ``K_1 K_2 / sqrt(K_1^2 + K_2^2)`` (0 if either is shut)."""
    if k_main <= 0.0 or k_valve <= 0.0:
        return 0.0
    return k_main * k_valve / math.sqrt(k_main * k_main + k_valve * k_valve)


def _attr(attrs: dict[str, str], name: str, where: str, path: str | None, default: float | None = None) -> float:
    raw = attrs.get(name)
    if raw is None:
        if default is not None:
            return default
        raise ModelError(where, None, f"attribute '{name}' is missing", path)
    try:
        return float(raw)
    except ValueError as err:
        raise ModelError(where, raw, f"attribute '{name}' must be a number", path) from err


def read_counterbalance(boom: Boom) -> list[CounterbalanceParams | None]:
    """The counterbalance valve of each actuator (None where there is none), actuator order.

    The element (``urdf/README.md``, "Counterbalance valves")::

        <breaker:counterbalance port="a" pilot_ratio="3" crack_pressure="2.0e7"
                                open_pressure_rise="3.0e6" flow_coefficient="1.2e-6" time_constant="0.08"/>

    Raises:
        ModelError: On a motor, or an attribute missing, not a number or out of range.
    """
    desc = boom.description
    out: list[CounterbalanceParams | None] = []
    for spec in desc.actuators:
        attrs = spec.extra.get(ELEMENT)
        if attrs is None:
            out.append(None)
            continue
        where = f"actuator {spec.name!r} breaker:{ELEMENT}"
        if spec.kind != "cylinder":
            raise ModelError(where, spec.kind, "counterbalance valves are modelled on cylinders only", desc.path)
        try:
            out.append(CounterbalanceParams(
                attrs.get("port", "a").strip().lower(),
                _attr(attrs, "pilot_ratio", where, desc.path),
                _attr(attrs, "crack_pressure", where, desc.path),
                _attr(attrs, "open_pressure_rise", where, desc.path),
                _attr(attrs, "flow_coefficient", where, desc.path),
                _attr(attrs, "time_constant", where, desc.path),
            ))
        except ModelError as err:
            raise ModelError(where, err.value, err.reason, desc.path) from None
    return out
