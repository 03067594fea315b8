"""The URDF's structure checked before any value is read: duplicated singleton elements,
malformed ``<origin>`` elements, incomplete ``<inertia>`` and empty or unsized geometry.

Pinocchio's URDF parser (urdfdom) prints an error for such elements and carries on with a
default (a missing origin at the identity, a missing inertia product at zero), so a file with a
typo in a joint's ``<origin xyz>`` would load with that joint at the wrong place. The reader calls
:func:`check_structure` first and refuses each of these naming the element, in one line.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

from breaker.errors import ModelError
from breaker.model.xml_reader import NS

#: Children that appear at most once in a parent, by the parent's tag.
_SINGLETONS: dict[str, tuple[str, ...]] = {
    "link": ("inertial",),
    "inertial": ("origin", "mass", "inertia"),
    "visual": ("origin", "geometry", "material"),
    "collision": ("origin", "geometry"),
    "joint": ("origin", "parent", "child", "axis", "limit", "dynamics", "mimic", "calibration", "safety_controller"),
    f"{NS}actuator": tuple(
        f"{NS}{t}"
        for t in (
            "bore", "rod", "stroke", "motor", "linkage", "valve", "chambers", "friction", "hose",
            "backlash", "counterbalance", "position_control",
        )
    ),
}

#: Top-level extension elements of which a boom has at most one.
_TOP_SINGLETONS = ("hydraulics", "hammer", "can", "thermal", "plant")

#: Largest plausible size of a link's shape (m): a boom is tens of metres at most (a file in
#: millimetres has shapes a thousand times too large).
MAX_SHAPE_M = 40.0

#: The shapes of a ``<geometry>`` and their attributes that must be positive lengths (m).
_SHAPES: dict[str, tuple[str, ...]] = {"box": ("size",), "cylinder": ("radius", "length"), "sphere": ("radius",), "mesh": ()}


def _name(el: ET.Element) -> str:
    return el.tag.replace(NS, "breaker:")


def _numbers(raw: str, count: int) -> list[float] | None:
    try:
        parts = [float(x) for x in raw.split()]
    except ValueError:
        return None
    if len(parts) != count or not all(math.isfinite(x) for x in parts):
        return None
    return parts


def _where(owner: str, el: ET.Element) -> str:
    return f"{owner} <{_name(el)}>"


def _check_origin(owner: str, el: ET.Element, path: str | None) -> None:
    for attr in ("xyz", "rpy"):
        raw = el.get(attr)
        values = _numbers(raw, 3) if raw is not None else [0.0]
        if values is None:
            raise ModelError(_where(owner, el), raw, f"attribute '{attr}' must be three finite numbers (m, rad)", path)
        if attr == "xyz" and math.hypot(*values) > MAX_SHAPE_M:
            raise ModelError(_where(owner, el), raw, f"offset is implausibly large for a boom (over {MAX_SHAPE_M:g} m: a file in millimetres?)", path)


def _check_geometry(owner: str, el: ET.Element, path: str | None) -> None:
    shapes = [c for c in el if c.tag in _SHAPES]
    if len(shapes) != 1 or len(list(el)) != 1:
        raise ModelError(_where(owner, el), [c.tag for c in el], f"must hold exactly one shape: {', '.join(_SHAPES)}", path)
    shape = shapes[0]
    where = f"{owner} <{shape.tag}>"
    if shape.tag == "mesh":
        if not shape.get("filename"):
            raise ModelError(where, None, "attribute 'filename' is missing", path)
        return
    for attr in _SHAPES[shape.tag]:
        raw = shape.get(attr)
        values = _numbers(raw, 3 if attr == "size" else 1) if raw is not None else None
        if values is None or min(values) <= 0.0:
            need = "three positive finite lengths" if attr == "size" else "a positive finite length"
            raise ModelError(where, raw, f"attribute '{attr}' must be {need} (m)", path)
        if max(values) > MAX_SHAPE_M:
            raise ModelError(where, raw, f"attribute '{attr}' is implausibly large for a boom (over {MAX_SHAPE_M:g} m: a file in millimetres?)", path)


def _owner(parent_name: str, el: ET.Element) -> str:
    name = el.get("name")
    tag = _name(el)
    return f"{tag} '{name}'" if name else (f"{parent_name} <{tag}>" if parent_name else f"<{tag}>")


def _walk(el: ET.Element, owner: str, path: str | None) -> None:
    here = _owner(owner, el) if el.tag in ("link", "joint", f"{NS}actuator") else (owner or _name(el))
    singles = _SINGLETONS.get(el.tag, ())
    seen: dict[str, int] = {}
    for child in el:
        if not isinstance(child.tag, str):
            continue
        seen[child.tag] = seen.get(child.tag, 0) + 1
        if child.tag in singles and seen[child.tag] > 1:
            raise ModelError(f"{here} <{_name(child)}>", seen[child.tag], "is given more than once (at most one)", path)
        if child.tag == "origin":
            _check_origin(here, child, path)
        elif child.tag == "geometry":
            _check_geometry(f"{here} <{_name(el)}>" if el.tag in ("visual", "collision") else here, child, path)
        elif child.tag == "inertia":
            missing = [k for k in ("ixx", "iyy", "izz", "ixy", "ixz", "iyz") if child.get(k) is None]
            if missing:
                raise ModelError(f"{here} <inertia>", None, f"attribute(s) {', '.join(missing)} missing (kg m^2; URDF needs all six)", path)
        if child.tag in ("inertial", "visual", "collision", "geometry"):
            _walk(child, here, path)
    if el.tag in ("visual", "collision") and el.find("geometry") is None:
        raise ModelError(f"{here} <{el.tag}>", None, "has no <geometry> (URDF needs one)", path)
    if el.tag == f"{NS}actuator":
        ends = [e.get("end") for e in el.findall(f"{NS}eye")]
        for end in set(ends):
            if ends.count(end) > 1:
                raise ModelError(f"{here} <breaker:eye end='{end}'>", ends.count(end), "is given more than once (one per end)", path)


def check_structure(root: ET.Element, path: str | None = None) -> None:
    """Refuse duplicated singletons, malformed origins, incomplete inertias and bad geometry.

    Raises:
        ModelError: Naming the element, the value and what is allowed.
    """
    counts: dict[str, int] = {}
    for el in root:
        if not isinstance(el.tag, str):
            continue
        if el.tag.startswith(NS):
            tag = el.tag[len(NS):]
            counts[tag] = counts.get(tag, 0) + 1
            if tag in _TOP_SINGLETONS and counts[tag] > 1:
                raise ModelError(f"breaker:{tag}", counts[tag], "is given more than once (at most one per boom)", path)
        if el.tag in ("link", "joint", f"{NS}actuator"):
            _walk(el, "", path)
