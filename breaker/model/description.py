"""Reading and validating a boom's URDF and its ``breaker:`` closed-chain metadata.

The URDF is parsed twice: here with the standard library, to check everything a physical boom
needs and to read the ``breaker:`` extension elements, and then by Pinocchio for the dynamics.
The format of the extension is documented in ``urdf/README.md``.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from breaker.errors import ModelError
from breaker.model.linkage import LinkageSpec

#: XML namespace of the extension elements.
NAMESPACE = "https://github.com/breaker-boom/breaker/urdf/1"
_NS = f"{{{NAMESPACE}}}"

_MOVABLE = ("revolute", "continuous", "prismatic")


@dataclass(frozen=True)
class EyeSpec:
    """One cylinder eye: a point fixed on a link.

    Attributes:
        link: The link the eye sits on.
        xyz: Position in that link's frame (m).
    """

    link: str
    xyz: tuple[float, float, float]


@dataclass(frozen=True)
class ActuatorSpec:
    """An actuator as written in the URDF extension (SI units).

    Attributes:
        name: Actuator name.
        kind: ``"cylinder"`` or ``"motor"``.
        joint: The joint it drives.
        base_eye: Cylinder eye on the proximal link (cylinders only).
        rod_eye: Cylinder eye on the distal link (cylinders only; None with a linkage).
        bore_m: Piston diameter (m).
        rod_m: Rod diameter (m).
        length_min_m: Shortest eye-to-eye length (m).
        length_max_m: Longest eye-to-eye length (m).
        displacement_m3: Motor displacement per revolution (m^3/rev, motors only).
        gear_ratio: Motor revolutions per joint revolution (motors only).
        extra: Further child elements (hydraulic parameters) by tag, as attribute dicts.
        linkage: The four-bar the cylinder drives its joint through, if any.
    """

    name: str
    kind: str
    joint: str
    base_eye: EyeSpec | None = None
    rod_eye: EyeSpec | None = None
    bore_m: float = 0.0
    rod_m: float = 0.0
    length_min_m: float = 0.0
    length_max_m: float = 0.0
    displacement_m3: float = 0.0
    gear_ratio: float = 1.0
    extra: dict[str, dict[str, str]] = field(default_factory=dict)
    linkage: LinkageSpec | None = None


@dataclass(frozen=True)
class JointSpec:
    """A URDF joint as far as validation needs it."""

    name: str
    type: str
    parent: str
    child: str
    lower: float
    upper: float
    velocity: float
    effort: float


@dataclass(frozen=True)
class BoomDescription:
    """Everything read from a boom's URDF besides what Pinocchio reads itself.

    Attributes:
        name: The robot name.
        xml: The URDF text.
        path: The file it came from, if any.
        links: Link names in file order.
        joints: Joints in file order.
        actuators: Actuators in the order of the joints they drive (several on one joint in
            file order).
        tool_link: The link (frame) at the tool tip.
        tool_axis: The tool axis in the tool link's frame (unit vector).
        extension: Top-level extension elements other than tool and actuators, by tag.
    """

    name: str
    xml: str
    path: str | None
    links: tuple[str, ...]
    joints: tuple[JointSpec, ...]
    actuators: tuple[ActuatorSpec, ...]
    tool_link: str
    tool_axis: tuple[float, float, float]
    extension: dict[str, tuple[dict[str, str], ...]] = field(default_factory=dict)

    @property
    def movable_joints(self) -> tuple[JointSpec, ...]:
        """Joints that move, in file order."""
        return tuple(j for j in self.joints if j.type in _MOVABLE)

    def parent_map(self) -> dict[str, tuple[str, str]]:
        """Child link -> (joint name, parent link)."""
        return {j.child: (j.name, j.parent) for j in self.joints}

    def chain(self, link: str) -> list[str]:
        """Joint names from the root to ``link``, root first."""
        parents = self.parent_map()
        out: list[str] = []
        while link in parents:
            joint, link = parents[link]
            out.append(joint)
        return out[::-1]


def read_description(source: str | Path, *, is_xml: bool = False) -> BoomDescription:
    """Parse and validate a URDF with its ``breaker:`` metadata.

    Args:
        source: A file path, or the URDF text itself when ``is_xml`` is true.
        is_xml: Whether ``source`` is XML text.

    Returns:
        The validated description.

    Raises:
        ModelError: The file is missing, is not XML, or describes no valid boom; the message
            names the element and the value at fault.
    """
    path: str | None = None
    if is_xml:
        text = str(source)
    else:
        path = str(source)
        try:
            text = Path(source).read_text(encoding="utf-8")
        except FileNotFoundError as err:
            raise ModelError("file", path, "does not exist") from err
        except UnicodeDecodeError as err:
            raise ModelError("file", path, f"is not a text (UTF-8) URDF file: byte {err.start} is not UTF-8") from err
        except OSError as err:
            raise ModelError("file", path, f"cannot be read: {err.strerror}") from err
    try:
        root = ET.fromstring(text)
    except ET.ParseError as err:
        raise ModelError("xml", str(err), "is not well-formed XML", path) from err
    if root.tag != "robot":
        raise ModelError("root element", root.tag, "must be <robot>", path)
    return _Reader(root, text, path).read()


class _Reader:
    def __init__(self, root: ET.Element, text: str, path: str | None):
        self.root = root
        self.text = text
        self.path = path

    def fail(self, element: str, value: object, reason: str) -> ModelError:
        return ModelError(element, value, reason, self.path)

    def number(
        self, el: ET.Element, attr: str, element: str, default: float | None = None
    ) -> float:
        raw = el.get(attr)
        if raw is None:
            if default is not None:
                return default
            raise self.fail(element, None, f"attribute '{attr}' is missing")
        try:
            value = float(raw)
        except ValueError as err:
            raise self.fail(element, raw, f"attribute '{attr}' must be a number") from err
        if not math.isfinite(value):
            raise self.fail(element, raw, f"attribute '{attr}' must be finite")
        return value

    def vector(
        self, el: ET.Element, attr: str, element: str, default: str | None = None
    ) -> tuple[float, float, float]:
        raw = el.get(attr, default)
        if raw is None:
            raise self.fail(element, None, f"attribute '{attr}' is missing")
        try:
            parts = [float(x) for x in raw.split()]
        except ValueError as err:
            raise self.fail(element, raw, f"attribute '{attr}' must be three numbers") from err
        if len(parts) != 3 or not all(math.isfinite(x) for x in parts):
            raise self.fail(element, raw, f"attribute '{attr}' must be three finite numbers")
        return (parts[0], parts[1], parts[2])

    def read(self) -> BoomDescription:
        name = self.root.get("name", "boom")
        links = self.read_links()
        joints = self.read_joints(links)
        tool_link, tool_axis = self.read_tool(links)
        actuators = self.read_actuators(links, joints)
        extension: dict[str, list[dict[str, str]]] = {}
        for el in self.root:
            if el.tag.startswith(_NS):
                tag = el.tag[len(_NS) :]
                if tag not in ("tool", "actuator"):
                    extension.setdefault(tag, []).append(dict(el.attrib))
        desc = BoomDescription(
            name=name,
            xml=self.text,
            path=self.path,
            links=tuple(links),
            joints=tuple(joints),
            actuators=tuple(actuators),
            tool_link=tool_link,
            tool_axis=tool_axis,
            extension={k: tuple(v) for k, v in extension.items()},
        )
        self.check_tree(desc)
        self.check_spans(desc)
        return desc

    def read_links(self) -> list[str]:
        links: list[str] = []
        movable_children = set()
        for joint in self.root.findall("joint"):
            child = joint.find("child")
            if joint.get("type") in _MOVABLE and child is not None:
                movable_children.add(child.get("link"))
        for el in self.root.findall("link"):
            name = el.get("name")
            if not name:
                raise self.fail("link", None, "has no name")
            if name in links:
                raise self.fail(f"link '{name}'", name, "is defined twice")
            links.append(name)
            inertial = el.find("inertial")
            if inertial is None:
                if name in movable_children:
                    raise self.fail(f"link '{name}'", None, "moves but has no <inertial> (mass)")
                continue
            self.check_inertial(name, inertial)
        if not links:
            raise self.fail("robot", None, "has no links")
        return links

    def check_inertial(self, link: str, inertial: ET.Element) -> None:
        element = f"link '{link}'"
        mass_el = inertial.find("mass")
        if mass_el is None:
            raise self.fail(element, None, "<inertial> has no <mass>")
        mass = self.number(mass_el, "value", element)
        if mass <= 0.0:
            raise self.fail(element, mass, "mass must be positive (kg)")
        inertia = inertial.find("inertia")
        if inertia is None:
            raise self.fail(element, None, "<inertial> has no <inertia>")
        v = {
            k: self.number(inertia, k, element, 0.0)
            for k in ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")
        }
        matrix = np.array(
            [
                [v["ixx"], v["ixy"], v["ixz"]],
                [v["ixy"], v["iyy"], v["iyz"]],
                [v["ixz"], v["iyz"], v["izz"]],
            ]
        )
        principal = np.linalg.eigvalsh(matrix)
        if principal[0] <= 0.0:
            raise self.fail(
                element,
                tuple(round(float(x), 6) for x in principal),
                "inertia must be positive definite (principal moments > 0, kg m^2)",
            )
        a, b, c = principal
        tol = 1e-9 * float(c)
        if a + b < c - tol:
            raise self.fail(
                element,
                tuple(round(float(x), 6) for x in principal),
                "principal moments break the triangle inequality (I1 + I2 >= I3)",
            )

    def read_joints(self, links: list[str]) -> list[JointSpec]:
        joints: list[JointSpec] = []
        names: set[str] = set()
        for el in self.root.findall("joint"):
            name = el.get("name")
            if not name:
                raise self.fail("joint", None, "has no name")
            element = f"joint '{name}'"
            if name in names:
                raise self.fail(element, name, "is defined twice")
            names.add(name)
            jtype = el.get("type", "")
            if jtype not in (*_MOVABLE, "fixed", "floating", "planar"):
                raise self.fail(
                    element, jtype, "type must be revolute, continuous, prismatic or fixed"
                )
            if jtype in ("floating", "planar", "continuous"):
                raise self.fail(element, jtype, "a boom joint must be revolute, prismatic or fixed")
            ends = []
            for tag in ("parent", "child"):
                sub = el.find(tag)
                link = sub.get("link") if sub is not None else None
                if link is None:
                    raise self.fail(element, None, f"has no <{tag} link=...>")
                if link not in links:
                    raise self.fail(
                        element, link, f"{tag} link does not exist; links: {', '.join(links)}"
                    )
                ends.append(link)
            lower = upper = velocity = effort = 0.0
            if jtype in _MOVABLE:
                limit = el.find("limit")
                if limit is None:
                    raise self.fail(
                        element, None, "has no <limit>; every moving joint needs position limits"
                    )
                if limit.get("lower") is None or limit.get("upper") is None:
                    raise self.fail(element, dict(limit.attrib), "<limit> needs lower and upper")
                lower = self.number(limit, "lower", element)
                upper = self.number(limit, "upper", element)
                velocity = self.number(limit, "velocity", element)
                effort = self.number(limit, "effort", element)
                if not lower < upper:
                    raise self.fail(element, (lower, upper), "limit lower must be below upper")
                if velocity <= 0.0:
                    raise self.fail(element, velocity, "velocity limit must be positive (rad/s)")
                if effort <= 0.0:
                    raise self.fail(element, effort, "effort limit must be positive (N m)")
                axis = el.find("axis")
                if axis is not None:
                    ax = np.array(self.vector(axis, "xyz", element))
                    if np.linalg.norm(ax) < 1e-9:
                        raise self.fail(element, axis.get("xyz"), "axis must be a non-zero vector")
            joints.append(JointSpec(name, jtype, ends[0], ends[1], lower, upper, velocity, effort))
        if not any(j.type in _MOVABLE for j in joints):
            raise self.fail("robot", None, "has no moving joints")
        return joints

    def read_tool(self, links: list[str]) -> tuple[str, tuple[float, float, float]]:
        tools = self.root.findall(f"{_NS}tool")
        if len(tools) != 1:
            raise self.fail(
                "breaker:tool", len(tools), "exactly one <breaker:tool link=... axis=...> is needed"
            )
        tool = tools[0]
        link = tool.get("link")
        if link not in links:
            raise self.fail("breaker:tool", link, f"link does not exist; links: {', '.join(links)}")
        axis = np.array(self.vector(tool, "axis", "breaker:tool", "1 0 0"))
        norm = float(np.linalg.norm(axis))
        if norm < 1e-9:
            raise self.fail("breaker:tool", tool.get("axis"), "axis must be a non-zero vector")
        axis = axis / norm
        return str(link), (float(axis[0]), float(axis[1]), float(axis[2]))

    def read_actuators(self, links: list[str], joints: list[JointSpec]) -> list[ActuatorSpec]:
        by_name = {j.name: j for j in joints}
        movable = [j.name for j in joints if j.type in _MOVABLE]
        out: list[ActuatorSpec] = []
        driven: dict[str, str] = {}
        for el in self.root.findall(f"{_NS}actuator"):
            name = el.get("name")
            if not name:
                raise self.fail("breaker:actuator", None, "has no name")
            element = f"actuator '{name}'"
            if any(a.name == name for a in out):
                raise self.fail(element, name, "is defined twice")
            kind = el.get("kind")
            joint = el.get("joint")
            if joint not in by_name or joint not in movable:
                raise self.fail(
                    element, joint, f"joint must be a moving joint: {', '.join(movable)}"
                )
            driven.setdefault(joint, name)  # several actuators may share a joint (twin cylinders)
            extra = {
                child.tag[len(_NS) :]: dict(child.attrib)
                for child in el
                if child.tag.startswith(_NS)
                and child.tag[len(_NS) :] not in ("eye", "bore", "rod", "stroke", "motor", "linkage")
            }
            if kind == "cylinder":
                out.append(self.read_cylinder(el, name, joint, links, extra))
            elif kind == "motor":
                motor = el.find(f"{_NS}motor")
                if motor is None:
                    raise self.fail(
                        element,
                        None,
                        "a motor needs <breaker:motor displacement=... gear_ratio=...>",
                    )
                disp = self.number(motor, "displacement", element)
                gear = self.number(motor, "gear_ratio", element)
                if disp <= 0.0:
                    raise self.fail(element, disp, "displacement must be positive (m^3/rev)")
                if gear <= 0.0:
                    raise self.fail(element, gear, "gear_ratio must be positive")
                out.append(
                    ActuatorSpec(
                        name, "motor", joint, displacement_m3=disp, gear_ratio=gear, extra=extra
                    )
                )
            else:
                raise self.fail(element, kind, "kind must be 'cylinder' or 'motor'")
        for joint_name in movable:
            if joint_name not in driven:
                raise self.fail(
                    f"joint '{joint_name}'",
                    None,
                    "is actuated but no <breaker:actuator joint=...> drives it",
                )
        return sorted(out, key=lambda a: movable.index(a.joint))

    def read_cylinder(
        self,
        el: ET.Element,
        name: str,
        joint: str,
        links: list[str],
        extra: dict[str, dict[str, str]],
    ) -> ActuatorSpec:
        element = f"actuator '{name}'"
        eyes: dict[str, EyeSpec] = {}
        for eye in el.findall(f"{_NS}eye"):
            end = eye.get("end")
            if end not in ("base", "rod"):
                raise self.fail(element, end, "eye end must be 'base' or 'rod'")
            link = eye.get("link")
            if link not in links:
                raise self.fail(
                    element, link, f"{end} eye link does not exist; links: {', '.join(links)}"
                )
            eyes[end] = EyeSpec(str(link), self.vector(eye, "xyz", element))
        linkage = self.read_linkage(el, element, "rod" in eyes)
        for end in ("base",) if linkage else ("base", "rod"):
            if end not in eyes:
                raise self.fail(element, None, f"has no <breaker:eye end='{end}' .../>")
        sizes: dict[str, float] = {}
        for tag in ("bore", "rod"):
            sub = el.find(f"{_NS}{tag}")
            if sub is None:
                raise self.fail(element, None, f"has no <breaker:{tag} diameter=...>")
            sizes[tag] = self.number(sub, "diameter", element)
            if sizes[tag] <= 0.0:
                raise self.fail(element, sizes[tag], f"{tag} diameter must be positive (m)")
        if sizes["rod"] >= sizes["bore"]:
            raise self.fail(
                element,
                (sizes["bore"], sizes["rod"]),
                "rod diameter must be smaller than the bore, else the rod-side area is not positive",
            )
        stroke = el.find(f"{_NS}stroke")
        if stroke is None:
            raise self.fail(element, None, "has no <breaker:stroke min=... max=...>")
        lo = self.number(stroke, "min", element)
        hi = self.number(stroke, "max", element)
        if not 0.0 < lo < hi:
            raise self.fail(element, (lo, hi), "stroke limits need 0 < min < max (m, eye to eye)")
        return ActuatorSpec(
            name,
            "cylinder",
            joint,
            eyes["base"],
            eyes.get("rod"),
            sizes["bore"],
            sizes["rod"],
            lo,
            hi,
            extra=extra,
            linkage=linkage,
        )

    def read_linkage(self, el: ET.Element, element: str, has_rod_eye: bool) -> LinkageSpec | None:
        found = el.findall(f"{_NS}linkage")
        if not found:
            return None
        if len(found) > 1 or has_rod_eye:
            raise self.fail(
                element,
                len(found),
                "a linkage cylinder has one <breaker:linkage> and no rod eye (the rod eye is "
                "the rocker-coupler pin)",
            )
        lk = found[0]
        lengths = {}
        for attr in ("rocker_length", "coupler_length"):
            lengths[attr] = self.number(lk, attr, element)
            if lengths[attr] <= 0.0:
                raise self.fail(element, lengths[attr], f"linkage {attr} must be positive (m)")
        branch = self.number(lk, "branch", element, 1.0)
        if branch not in (1.0, -1.0):
            raise self.fail(element, branch, "linkage branch must be 1 or -1")
        return LinkageSpec(
            self.vector(lk, "rocker_pivot", element),
            lengths["rocker_length"],
            self.vector(lk, "coupler_pin", element),
            lengths["coupler_length"],
            branch,
        )

    def check_tree(self, desc: BoomDescription) -> None:
        children = [j.child for j in desc.joints]
        for link in set(children):
            if children.count(link) > 1:
                raise self.fail(
                    f"link '{link}'", link, "is the child of more than one joint (not a tree)"
                )
        roots = [link for link in desc.links if link not in children]
        if len(roots) != 1:
            raise self.fail("robot", roots, "must have exactly one root link")

    def check_spans(self, desc: BoomDescription) -> None:
        for act in desc.actuators:
            if act.kind != "cylinder":
                continue
            if act.base_eye is None:  # read_cylinder guarantees it
                continue
            if act.linkage is not None:
                joint = next(j for j in desc.joints if j.name == act.joint)
                if act.base_eye.link != joint.parent:
                    raise self.fail(
                        f"actuator '{act.name}'",
                        act.base_eye.link,
                        f"a linkage cylinder's base eye must sit on joint '{act.joint}''s "
                        f"parent link '{joint.parent}' (the rocker pivots there too)",
                    )
                continue
            if act.rod_eye is None:
                continue
            base_chain = desc.chain(act.base_eye.link)
            rod_chain = desc.chain(act.rod_eye.link)
            if act.joint in base_chain or act.joint not in rod_chain:
                raise self.fail(
                    f"actuator '{act.name}'",
                    (act.base_eye.link, act.rod_eye.link),
                    f"eyes must sit on either side of joint '{act.joint}' "
                    "(base eye proximal, rod eye distal to it)",
                )
