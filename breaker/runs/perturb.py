"""A perturbed copy of a boom's URDF: the plant of one campaign run.

Only the URDF text is edited (standard URDF and the ``breaker:`` extension of
``urdf/README.md``), so the simulator reads the perturbed boom through its public constructor
like any other boom:

* every link with an ``<inertial>``: mass and inertia times ``plant.link_mass_scale`` (the hammer,
  the massive link carrying the tool frame, times ``plant.hammer_mass_scale`` instead), the
  centre of mass (``<inertial><origin xyz>``) moved by ``plant.com_offset_m`` per axis;
* every ``<breaker:valve>``: ``overlap_extend`` and ``overlap_retract`` plus
  ``plant.overlap_offset`` each (kept within [0, 0.95]), ``nominal_flow`` times
  ``plant.flow_gain_scale``;
* every ``<breaker:friction>``: ``coulomb``, ``static`` and ``viscous`` times
  ``plant.friction_scale`` (one factor per actuator);
* ``<breaker:hydraulics>``: ``bulk_modulus`` times ``plant.bulk_modulus_scale``,
  ``supply_pressure`` plus ``plant.supply_pressure_offset_pa`` (kept between the tank pressure
  and the relief setting).

:func:`perturb_real_physics` moves, from a stream of its own, the physics only real-boom plants
(``urdf/plants/``) carry, where the element is present: per-direction flow gains, metering
notches, hoses' wall modulus, gear backlash, the command delay and counterbalance valves.
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET

from breaker.errors import ModelError
from breaker.runs.envelope import Drawer

_OVERLAP_MAX = 0.95


def _ns(xml: str) -> str:
    m = re.search(r'xmlns:breaker="([^"]+)"', xml)
    if m is None:
        raise ModelError("robot", "xmlns:breaker", "the URDF declares no breaker: namespace")
    return m.group(1)


def _f(el: ET.Element, attr: str) -> float:
    return float(el.attrib[attr])


def _set(el: ET.Element, attr: str, value: float) -> None:
    el.attrib[attr] = repr(float(value))


def hammer_link(root: ET.Element, ns: str) -> str:
    """The massive link that carries the tool frame (``<breaker:tool link>``).

    Raises:
        ModelError: No tool element, or no link with an inertial above the tool frame.
    """
    tool = root.find(f"{{{ns}}}tool")
    if tool is None:
        raise ModelError("breaker:tool", None, "missing")
    parent_of = {j.find("child").attrib["link"]: j.find("parent").attrib["link"]  # type: ignore[union-attr]
                 for j in root.findall("joint") if j.find("child") is not None and j.find("parent") is not None}
    links = {link.attrib["name"]: link for link in root.findall("link")}
    name: str | None = tool.attrib["link"]
    while name is not None:
        link = links.get(name)
        if link is not None and link.find("inertial") is not None:
            return name
        name = parent_of.get(name)
    raise ModelError("breaker:tool", tool.attrib["link"], "no link with an <inertial> carries the tool frame")


def perturb_urdf(xml: str, drawer: Drawer) -> str:
    """The URDF text of a perturbed plant; every drawn value goes into ``drawer.values``.

    Raises:
        ModelError: The URDF lacks an element the perturbation needs.
    """
    ns = _ns(xml)
    ET.register_namespace("breaker", ns)
    root = ET.fromstring(xml)
    hammer = hammer_link(root, ns)
    for link in root.findall("link"):
        inertial = link.find("inertial")
        if inertial is None:
            continue
        name = link.attrib["name"]
        key, col = ("plant.hammer_mass_scale", "plant.hammer_mass_scale") if name == hammer else (
            "plant.link_mass_scale", f"plant.mass_scale.{name}")
        s = drawer.draw(key, col, 1.0)
        mass = inertial.find("mass")
        inertia = inertial.find("inertia")
        if mass is None or inertia is None:
            raise ModelError(f"link {name!r}", None, "an <inertial> needs <mass> and <inertia>")
        _set(mass, "value", _f(mass, "value") * s)
        for attr in ("ixx", "iyy", "izz", "ixy", "ixz", "iyz"):
            if attr in inertia.attrib:
                _set(inertia, attr, _f(inertia, attr) * s)
        origin = inertial.find("origin")
        if origin is None:
            origin = ET.SubElement(inertial, "origin", {"xyz": "0 0 0", "rpy": "0 0 0"})
        xyz = [float(v) for v in origin.attrib.get("xyz", "0 0 0").split()]
        for axis, c in enumerate("xyz"):
            xyz[axis] += drawer.draw("plant.com_offset_m", f"plant.com_{c}_m.{name}", 0.0)
        origin.attrib["xyz"] = " ".join(repr(v) for v in xyz)
    for act in root.findall(f"{{{ns}}}actuator"):
        name = act.attrib.get("name", "?")
        valve = act.find(f"{{{ns}}}valve")
        if valve is not None:
            both = valve.attrib.pop("overlap", None)
            for direction in ("extend", "retract"):
                attr = f"overlap_{direction}"
                nominal = float(valve.attrib.get(attr, both if both is not None else "0"))
                d = drawer.draw("plant.overlap_offset", f"plant.overlap_{direction}_offset.{name}", 0.0)
                _set(valve, attr, min(max(nominal + d, 0.0), _OVERLAP_MAX))
            g = drawer.draw("plant.flow_gain_scale", f"plant.flow_gain_scale.{name}", 1.0)
            _set(valve, "nominal_flow", _f(valve, "nominal_flow") * g)
        friction = act.find(f"{{{ns}}}friction")
        if friction is not None:
            s = drawer.draw("plant.friction_scale", f"plant.friction_scale.{name}", 1.0)
            for attr in ("coulomb", "static", "viscous"):
                if attr in friction.attrib:
                    _set(friction, attr, _f(friction, attr) * s)
    hyd = root.find(f"{{{ns}}}hydraulics")
    if hyd is not None:
        _set(hyd, "bulk_modulus", _f(hyd, "bulk_modulus") * drawer.draw("plant.bulk_modulus_scale", "plant.bulk_modulus_scale", 1.0))
        d = drawer.draw("plant.supply_pressure_offset_pa", "plant.supply_pressure_offset_pa", 0.0)
        lo, hi = _f(hyd, "tank_pressure") + 1.0e5, _f(hyd, "relief_pressure")
        _set(hyd, "supply_pressure", min(max(_f(hyd, "supply_pressure") + d, lo), hi))
    root.attrib["name"] = root.attrib.get("name", "boom")
    return ET.tostring(root, encoding="unicode")


#: (element, attribute, spec key, lowest value kept) of the real-boom physics, per actuator.
_REAL_PHYSICS = (
    ("valve", "flow_gain_extend", "plant.side_flow_gain_scale", 1e-3),
    ("valve", "flow_gain_retract", "plant.side_flow_gain_scale", 1e-3),
    ("valve", "notch_extend", "plant.notch_scale", 0.0),
    ("valve", "notch_retract", "plant.notch_scale", 0.0),
    ("hose", "bulk_modulus", "plant.hose_modulus_scale", 1.0e6),
    ("backlash", "angle", "plant.backlash_scale", 0.0),
    ("counterbalance", "crack_pressure", "plant.counterbalance_crack_scale", 1.0e5),
    ("counterbalance", "pilot_ratio", "plant.counterbalance_pilot_ratio_scale", 0.1),
    ("counterbalance", "time_constant", "plant.counterbalance_time_constant_scale", 1e-3),
)


def perturb_real_physics(xml: str, drawer: Drawer) -> str:
    """The URDF text with the real-boom physics present in it scaled by their spec keys.

    One draw per attribute present (``plant.side_flow_gain_scale`` per valve and direction,
    ``plant.notch_scale`` per notch, kept below ``1 - overlap``, ``plant.hose_modulus_scale``,
    ``plant.backlash_scale``, the three ``plant.counterbalance_*_scale``, and
    ``plant.command_delay_scale`` on ``<breaker:hydraulics command_delay>``); a URDF without
    them (a controller's nominal model) comes back unchanged and draws nothing.

    Raises:
        ModelError: The URDF declares no ``breaker:`` namespace.
    """
    ns = _ns(xml)
    ET.register_namespace("breaker", ns)
    root = ET.fromstring(xml)
    changed = False
    for act in root.findall(f"{{{ns}}}actuator"):
        name = act.attrib.get("name", "?")
        valve = act.find(f"{{{ns}}}valve")
        if valve is not None and "flow_gain" in valve.attrib:
            both = valve.attrib.pop("flow_gain")
            for direction in ("extend", "retract"):
                valve.attrib.setdefault(f"flow_gain_{direction}", both)
        for tag, attr, key, floor in _REAL_PHYSICS:
            el = act.find(f"{{{ns}}}{tag}")
            if el is None or attr not in el.attrib:
                continue
            value = max(_f(el, attr) * drawer.draw(key, f"{key}.{attr}.{name}", 1.0), floor)
            if tag == "valve" and attr.startswith("notch_"):
                side = attr.removeprefix("notch_")
                overlap = float(el.attrib.get(f"overlap_{side}", el.attrib.get("overlap", "0")))
                value = min(value, 0.99 * (1.0 - overlap))
            _set(el, attr, value)
            changed = True
    hyd = root.find(f"{{{ns}}}hydraulics")
    if hyd is not None and "command_delay" in hyd.attrib:
        key = "plant.command_delay_scale"
        _set(hyd, "command_delay", _f(hyd, "command_delay") * drawer.draw(key, f"{key}.command_delay.hydraulics", 1.0))
        changed = True
    return ET.tostring(root, encoding="unicode") if changed else xml
