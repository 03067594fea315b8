"""One valve section feeding several actuators of a joint (twin lift cylinders on one spool).

Written ``<breaker:valve ... shared_with="lift_cylinder_right"/>`` in the valve's owner; the
members named have no ``<breaker:valve>`` of their own (``urdf/README.md``).
:func:`~breaker.model.hydraulics.read_hydraulics` gives each member its share of the one valve
(:func:`share_valve`) and lists the groups in ``Hydraulics.shared_valves``; the controller's
deadband compensation sends every member the group's one spool set-point.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import TYPE_CHECKING

from breaker.errors import ModelError
from breaker.model.actuator_xml import ActuatorSpec
from breaker.model.description import BoomDescription

if TYPE_CHECKING:
    from breaker.model.hydraulics import ValveParams


def areas(spec: ActuatorSpec) -> tuple[float, float]:
    """Piston- and rod-side area (m^2; a motor's displacement per radian, m^3/rad)."""
    if spec.kind == "motor":
        a = spec.displacement_m3 / (2.0 * math.pi)
        return a, a
    a1 = 0.25 * math.pi * spec.bore_m**2
    return a1, a1 - 0.25 * math.pi * spec.rod_m**2


def share_valve(valve: ValveParams, area_1: float, area_2: float, total_1: float, total_2: float) -> ValveParams:
    """One member's share of a valve section feeding several actuators in parallel.

    The members' ports are joined (their chambers see one supply and one return edge), so the
    valve's flow parts among them by their areas: on the extend side ``A_1 / sum A_1`` of the
    nominal flow, on the retract side ``A_2 / sum A_2``; overlaps, notches and spool dynamics
    are the one spool's.

    Args:
        valve: The whole valve, as written.
        area_1: This member's piston-side area (m^2).
        area_2: Its rod-side area (m^2).
        total_1: The group's piston-side areas summed (m^2).
        total_2: Its rod-side areas summed (m^2).
    """
    f_ext, f_ret = area_1 / total_1, area_2 / total_2
    return replace(
        valve,
        nominal_flow=valve.nominal_flow * f_ext,
        flow_gain_retract=valve.flow_gain_retract * f_ret / f_ext,
    )


def valve_owners(description: BoomDescription) -> dict[str, str]:
    """Member name -> the actuator whose ``<breaker:valve shared_with=...>`` lists it.

    Raises:
        ModelError: A member is unknown, drives another joint, has its own valve, or is listed twice.
    """
    path = description.path
    by_name = {a.name: a for a in description.actuators}
    owner: dict[str, str] = {}
    for spec in description.actuators:
        raw = spec.extra.get("valve", {}).get("shared_with")
        if raw is None:
            continue
        e = f"actuator '{spec.name}' breaker:valve"
        members = raw.split()
        if not members:
            raise ModelError(e, raw, "shared_with must name the other actuators this valve feeds", path)
        for m in members:
            if m not in by_name or m == spec.name:
                others = ", ".join(a for a in by_name if a != spec.name)
                raise ModelError(e, m, f"shared_with must name other actuators of this boom: {others}", path)
            if by_name[m].joint != spec.joint:
                raise ModelError(
                    e, m, f"a shared valve feeds actuators of one joint ('{spec.joint}'; '{m}' drives '{by_name[m].joint}')", path
                )
            if "valve" in by_name[m].extra:
                raise ModelError(f"actuator '{m}' breaker:valve", m, f"is fed by the valve of '{spec.name}' (shared_with): it has no <breaker:valve> of its own", path)
            if m in owner:
                raise ModelError(e, m, f"is already fed by the valve of '{owner[m]}'", path)
            owner[m] = spec.name
    return owner
