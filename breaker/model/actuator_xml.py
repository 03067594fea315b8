"""Reading the ``<breaker:actuator>`` elements of a URDF: cylinders, motors, linkages, eye spans."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from breaker.model.linkage import LinkageSpec
from breaker.model.xml_reader import MOVABLE, NS, XmlReader

if TYPE_CHECKING:
    import xml.etree.ElementTree as ET

    from breaker.model.description import BoomDescription, JointSpec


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


class ActuatorReader(XmlReader):
    """The actuator part of the URDF reader (mixed into the description's reader)."""

    def read_actuators(self, links: list[str], joints: list[JointSpec]) -> list[ActuatorSpec]:
        by_name = {j.name: j for j in joints}
        movable = [j.name for j in joints if j.type in MOVABLE]
        out: list[ActuatorSpec] = []
        driven: dict[str, str] = {}
        for el in self.root.findall(f"{NS}actuator"):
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
                child.tag[len(NS) :]: dict(child.attrib)
                for child in el
                if child.tag.startswith(NS)
                and child.tag[len(NS) :] not in ("eye", "bore", "rod", "stroke", "motor", "linkage")
            }
            if kind == "cylinder":
                out.append(self.read_cylinder(el, name, joint, links, extra))
            elif kind == "motor":
                motor = el.find(f"{NS}motor")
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
        for eye in el.findall(f"{NS}eye"):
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
            sub = el.find(f"{NS}{tag}")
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
        stroke = el.find(f"{NS}stroke")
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
        found = el.findall(f"{NS}linkage")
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
