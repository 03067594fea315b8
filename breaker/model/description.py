"""Reading and validating a boom's URDF and its ``breaker:`` closed-chain metadata.

The URDF is parsed twice: here with the standard library, to check everything a physical boom
needs and to read the ``breaker:`` extension elements, and then by Pinocchio for the dynamics.
The format of the extension is documented in ``urdf/README.md``.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from breaker.errors import ModelError
from breaker.model.actuator_xml import ActuatorReader, ActuatorSpec, EyeSpec
from breaker.model.structure import check_structure
from breaker.model.xml_reader import MOVABLE as _MOVABLE
from breaker.model.xml_reader import NAMESPACE
from breaker.model.xml_reader import NS as _NS

__all__ = ["NAMESPACE", "ActuatorSpec", "BoomDescription", "EyeSpec", "JointSpec", "read_description"]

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
        tool_radius_m: Radius of the tool tip (m): the optional ``radius`` of
            ``<breaker:tool>``, 0 (a point) without.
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
    tool_radius_m: float = 0.0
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
    check_structure(root, path)
    return _Reader(root, text, path).read()


class _Reader(ActuatorReader):
    def read(self) -> BoomDescription:
        name = self.root.get("name", "boom")
        links = self.read_links()
        joints = self.read_joints(links)
        tool_link, tool_axis, tool_radius = self.read_tool(links)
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
            tool_radius_m=tool_radius,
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

    def read_tool(self, links: list[str]) -> tuple[str, tuple[float, float, float], float]:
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
        radius = self.number(tool, "radius", "breaker:tool", 0.0)
        if radius < 0.0:
            raise self.fail("breaker:tool", radius, "radius must be a finite number >= 0 (m)")
        return str(link), (float(axis[0]), float(axis[1]), float(axis[2])), radius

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
