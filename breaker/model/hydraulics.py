"""The hydraulic parameters of a boom, read from its URDF's ``breaker:`` extension.

The dataclasses live in :mod:`breaker.model.hydraulics_params`; this module reads them from the
URDF and re-exports them (import them from here).

The simulator needs them all; the control layer needs the valve overlap (for deadband
compensation). The elements are documented in ``urdf/README.md`` (section "Hydraulics"):

* one top-level ``<breaker:hydraulics supply_pressure=... tank_pressure=... relief_pressure=...
  pump_flow=... bulk_modulus=.../>``,
* one top-level ``<breaker:hammer blow_frequency=... percussive_force=... min_feed_force=.../>``,
* inside every ``<breaker:actuator>``: ``<breaker:valve .../>``, ``<breaker:chambers .../>``
  and ``<breaker:friction .../>``; optionally ``<breaker:hose .../>`` (hose compliance) and, on
  a motor, ``<breaker:backlash .../>`` (gear play).

The optional elements and attributes (per-direction flow gain and notches of the valve, hoses,
backlash, the command path's delay) describe physics a real boom has beyond the nominal model;
absent, they take values that leave the simulator exactly as without them.

For a cylinder, friction is a force (N) against the stroke velocity (m/s); for a motor it is a
torque on the motor shaft (N m) against the shaft speed (rad/s), the motor's "stroke" being its
shaft angle. SI units throughout.
"""

from __future__ import annotations

import math

from breaker.errors import ModelError
from breaker.model.description import BoomDescription
from breaker.model.hydraulics_params import (
    ActuatorHydraulics,
    ChamberParams,
    FrictionParams,
    HammerParams,
    HoseParams,
    Hydraulics,
    ValveParams,
)
from breaker.model.shared_valve import areas as member_areas
from breaker.model.shared_valve import share_valve, valve_owners

__all__ = [
    "ActuatorHydraulics",
    "ChamberParams",
    "FrictionParams",
    "HammerParams",
    "HoseParams",
    "Hydraulics",
    "ValveParams",
    "read_hydraulics",
]


def _number(
    attrs: dict[str, str], attr: str, element: str, path: str | None, default: float | None = None
) -> float:
    raw = attrs.get(attr)
    if raw is None:
        if default is not None:
            return default
        raise ModelError(element, None, f"attribute '{attr}' is missing", path)
    try:
        value = float(raw)
    except ValueError as err:
        raise ModelError(element, raw, f"attribute '{attr}' must be a number", path) from err
    if not math.isfinite(value):
        raise ModelError(element, raw, f"attribute '{attr}' must be finite", path)
    return value


def _rethrow(err: ModelError, element: str, path: str | None) -> ModelError:
    return ModelError(element, err.value, err.reason, path)


def read_hydraulics(description: BoomDescription) -> Hydraulics:
    """Read and validate the hydraulic parameters of a boom.

    Args:
        description: The parsed URDF (``boom.description``).

    Returns:
        The parameters, actuators in the boom's actuator order.

    Raises:
        ModelError: An element or attribute is missing, not a number, or out of range; the
            message names the element and the value.
    """
    path = description.path
    ext = description.extension
    top = ext.get("hydraulics", ())
    if len(top) != 1:
        raise ModelError(
            "breaker:hydraulics",
            len(top),
            "exactly one <breaker:hydraulics supply_pressure=... tank_pressure=... relief_pressure=... "
            "pump_flow=... bulk_modulus=.../> is needed",
            path,
        )
    h = top[0]
    el = "breaker:hydraulics"
    values = {
        k: _number(h, k, el, path)
        for k in (
            "supply_pressure",
            "tank_pressure",
            "relief_pressure",
            "pump_flow",
            "bulk_modulus",
        )
    }
    hammers = ext.get("hammer", ())
    if len(hammers) != 1:
        raise ModelError(
            "breaker:hammer",
            len(hammers),
            "exactly one <breaker:hammer blow_frequency=... percussive_force=... min_feed_force=.../> is needed",
            path,
        )
    hm = hammers[0]
    try:
        hammer = HammerParams(
            _number(hm, "blow_frequency", "breaker:hammer", path),
            _number(hm, "percussive_force", "breaker:hammer", path),
            _number(hm, "min_feed_force", "breaker:hammer", path),
        )
    except ModelError as err:
        raise _rethrow(err, err.element, path) from None
    owners = valve_owners(description)
    by_name = {a.name: a for a in description.actuators}
    actuators = []
    for spec in description.actuators:
        where = f"actuator '{spec.name}'"
        parts: dict[str, dict[str, str]] = {}
        owner = by_name[owners.get(spec.name, spec.name)]
        if spec.name in owners:
            parts["valve"] = owner.extra["valve"]
        for tag in ("valve", "chambers", "friction"):
            if tag in parts:
                continue
            if tag not in spec.extra:
                raise ModelError(
                    f"{where} breaker:{tag}", None, f"<breaker:{tag} .../> is missing", path
                )
            parts[tag] = spec.extra[tag]
        try:
            v = parts["valve"]
            e = f"{where} breaker:valve"
            ov_ext = _number(v, "overlap_extend", e, path, _number(v, "overlap", e, path, -1.0))
            ov_ret = _number(v, "overlap_retract", e, path, _number(v, "overlap", e, path, -1.0))
            if ov_ext < 0.0 or ov_ret < 0.0:
                raise ModelError(
                    e,
                    (ov_ext, ov_ret),
                    "needs overlap (or overlap_extend and overlap_retract) in [0, 1)",
                    path,
                )
            valve = ValveParams(
                _number(v, "nominal_flow", e, path),
                _number(v, "nominal_pressure_drop", e, path),
                ov_ext,
                ov_ret,
                _number(v, "bandwidth", e, path),
                _number(v, "damping", e, path),
                _number(v, "flow_gain_extend", e, path, _number(v, "flow_gain", e, path, 1.0)),
                _number(v, "flow_gain_retract", e, path, _number(v, "flow_gain", e, path, 1.0)),
                _number(v, "notch_extend", e, path, _number(v, "notch", e, path, 0.0)),
                _number(v, "notch_retract", e, path, _number(v, "notch", e, path, 0.0)),
            )
            c = parts["chambers"]
            e = f"{where} breaker:chambers"
            dead = _number(c, "dead_volume", e, path, -1.0)
            dead_a = _number(c, "dead_volume_a", e, path, dead)
            dead_b = _number(c, "dead_volume_b", e, path, dead)
            if dead_a == -1.0 or dead_b == -1.0:
                raise ModelError(
                    e, None, "needs dead_volume (or dead_volume_a and dead_volume_b) (m^3)", path
                )
            chambers = ChamberParams(dead_a, dead_b, _number(c, "leakage", e, path))
            f = parts["friction"]
            e = f"{where} breaker:friction"
            coulomb = _number(f, "coulomb", e, path)
            stribeck = _number(f, "stribeck_velocity", e, path)
            friction = FrictionParams(
                coulomb,
                _number(f, "static", e, path, coulomb),
                stribeck,
                _number(f, "viscous", e, path),
                _number(f, "smoothing_velocity", e, path, 0.1 * stribeck),
            )
            hose = None
            if "hose" in spec.extra:
                hs = spec.extra["hose"]
                e = f"{where} breaker:hose"
                vol = _number(hs, "volume", e, path, 0.0)
                hose = HoseParams(
                    _number(hs, "volume_a", e, path, vol),
                    _number(hs, "volume_b", e, path, vol),
                    _number(hs, "bulk_modulus", e, path),
                )
            backlash = 0.0
            if "backlash" in spec.extra:
                e = f"{where} breaker:backlash"
                if spec.kind != "motor":
                    raise ModelError(e, spec.kind, "backlash is modelled for motors (gear trains) only", path)
                backlash = _number(spec.extra["backlash"], "angle", e, path)
            members = [owner.name, *(m for m, o in owners.items() if o == owner.name)]
            if len(members) > 1:
                areas = [member_areas(by_name[m]) for m in members]
                a1, a2 = member_areas(spec)
                valve = share_valve(valve, a1, a2, sum(a[0] for a in areas), sum(a[1] for a in areas))
            act_hyd = ActuatorHydraulics(spec.name, valve, chambers, friction, hose, backlash)
        except ModelError as err:
            element = err.element if err.element.startswith(where) else f"{where} {err.element}"
            raise _rethrow(err, element, path) from None
        actuators.append(act_hyd)
    try:
        return Hydraulics(
            values["supply_pressure"],
            values["tank_pressure"],
            values["relief_pressure"],
            values["pump_flow"],
            values["bulk_modulus"],
            tuple(actuators),
            hammer,
            _number(h, "command_delay", el, path, 0.0),
            tuple(
                (o, *(m for m, o2 in owners.items() if o2 == o)) for o in dict.fromkeys(owners.values())
            ),
        )
    except ModelError as err:
        raise _rethrow(err, err.element, path) from None
