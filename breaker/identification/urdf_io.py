"""Writing identified parameters back: a URDF with new inertials, and a friction file.

The URDF is the input file with only the ``<inertial>`` of each moving body replaced (mass,
centre of mass, inertia about it in the link frame); comments (the header before the root
element too) and every ``breaker:`` element stay, so the file loads wherever the original does. Where ``friction`` is given, the
``coulomb`` and ``viscous`` attributes of each actuator's existing ``<breaker:friction>`` are
set to the identified means (``static`` is raised to at least ``coulomb``); the full estimate, both
directions and standard deviations, goes to a TOML file beside it. A body that Pinocchio
merged from several links through fixed joints gets the whole identified inertia on the
moving joint's child link and the other links lose their ``<inertial>``.
"""

from __future__ import annotations

import re
import shutil
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pinocchio as pin

from breaker.errors import IdentificationError
from breaker.identification.estimate import BodyInertia, FrictionEstimate
from breaker.model import NAMESPACE, Boom

_NS = f"{{{NAMESPACE}}}"


def _fmt(x: float) -> str:
    return f"{x:.9g}"


def urdf_with_inertials(
    boom: Boom,
    bodies: Sequence[BodyInertia],
    friction: Sequence[FrictionEstimate] | None = None,
) -> str:
    """The boom's URDF text with ``bodies`` as its inertials (and ``friction``, if given).

    Raises:
        IdentificationError: A body names no joint of the boom, or a mass is not positive.
    """
    ET.register_namespace("breaker", NAMESPACE)
    parser = ET.XMLParser(target=ET.TreeBuilder(insert_comments=True))
    root = ET.fromstring(boom.description.xml, parser=parser)
    links = {el.get("name"): el for el in root.findall("link")}
    model = boom.model
    for body in bodies:
        j = model.getJointId(body.joint)
        if j >= model.njoints:
            raise IdentificationError(f"body '{body.joint}'", f"is not a joint of the boom; joints: {boom.joint_names}")
        if not body.mass > 0.0:
            raise IdentificationError(f"body '{body.joint}'", f"mass must be positive (kg), got {body.mass!r}")
        attached = [
            f.name for f in model.frames if f.type == pin.FrameType.BODY and f.parentJoint == j
        ]
        child = next(js.child for js in boom.description.joints if js.name == body.joint)
        for name in attached:
            link = links.get(name)
            if link is None:
                continue
            old = link.find("inertial")
            if old is not None:
                link.remove(old)
        link = links[child]
        inertial = ET.Element("inertial")
        ET.SubElement(inertial, "origin", xyz=" ".join(_fmt(x) for x in body.com), rpy="0 0 0")
        ET.SubElement(inertial, "mass", value=_fmt(body.mass))
        i = np.asarray(body.inertia)
        ET.SubElement(
            inertial,
            "inertia",
            ixx=_fmt(i[0, 0]),
            ixy=_fmt(i[0, 1]),
            ixz=_fmt(i[0, 2]),
            iyy=_fmt(i[1, 1]),
            iyz=_fmt(i[1, 2]),
            izz=_fmt(i[2, 2]),
        )
        inertial.tail = "\n    "
        inertial.text = "\n      "
        link.insert(0, inertial)
    if friction is not None:
        by_name = {f.actuator: f for f in friction}
        for act in root.findall(f"{_NS}actuator"):
            est = by_name.get(act.get("name", ""))
            if est is None:
                continue
            el = act.find(f"{_NS}friction")
            if el is None:
                continue
            el.set("coulomb", _fmt(est.coulomb))
            el.set("viscous", _fmt(est.viscous))
            static = float(el.get("static", "0") or 0.0)
            if static < est.coulomb:
                el.set("static", _fmt(est.coulomb))
    # the comments before the root element (the file's header) are not in the tree: kept as text
    head = re.match(r"\s*(?:<\?xml[^>]*\?>)?(.*?)(?=<robot\b)", boom.description.xml, flags=re.S)
    prolog = head.group(1).strip() if head is not None else ""
    text = ET.tostring(root, encoding="unicode", xml_declaration=True)
    if prolog:
        decl, _, rest = text.partition("\n")
        text = f"{decl}\n{prolog}\n{rest}"
    return text


def friction_toml(friction: Sequence[FrictionEstimate], boom_name: str) -> str:
    """The friction estimate as TOML text (one table per actuator; N, N s/m or N m, N m s/rad)."""
    lines = [
        f"# identified actuator friction of boom {boom_name!r}: F = Fc sign(c_dot) + Fv c_dot",
        "# cylinders: N and N s/m against the stroke velocity; motors: N m and N m s/rad of the shaft",
        "",
    ]
    for f in friction:
        lines += [
            f"[friction.{f.actuator}]",
            f"coulomb_extend = {_fmt(f.coulomb_extend)}",
            f"coulomb_retract = {_fmt(f.coulomb_retract)}",
            f"viscous_extend = {_fmt(f.viscous_extend)}",
            f"viscous_retract = {_fmt(f.viscous_retract)}",
            "std = [" + ", ".join(_fmt(s) for s in f.std) + "]  # same order",
            f"offset = {_fmt(f.offset)}  # constant force (sensor offsets), not friction",
            "",
        ]
    return "\n".join(lines)


def write_results(
    boom: Boom,
    bodies: Sequence[BodyInertia],
    friction: Sequence[FrictionEstimate],
    out_dir: str | Path,
    report: str | None = None,
) -> dict[str, Path]:
    """Write ``<name>_identified.urdf``, ``<name>_friction.toml`` (and a report) into ``out_dir``.

    Files that the URDF's top-level ``breaker:`` elements name relative to it (e.g. the CAN
    database) are copied along, so relative references still resolve.

    Returns:
        The written paths by kind (``"urdf"``, ``"friction"``, ``"report"``).
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = {"urdf": out / f"{boom.name}_identified.urdf", "friction": out / f"{boom.name}_friction.toml"}
    paths["urdf"].write_text(urdf_with_inertials(boom, bodies, friction))
    paths["friction"].write_text(friction_toml(friction, boom.name))
    if report is not None:
        paths["report"] = out / f"{boom.name}_identification.txt"
        paths["report"].write_text(report + "\n")
    src = boom.description.path
    if src is not None:
        src_dir = Path(src).parent
        for entries in boom.description.extension.values():
            for attrs in entries:
                for value in attrs.values():
                    cand = src_dir / value
                    if value and not Path(value).is_absolute() and cand.is_file() and not (out / value).exists():
                        (out / value).parent.mkdir(parents=True, exist_ok=True)
                        shutil.copyfile(cand, out / value)
    return paths


def perturbed_urdf(boom: Boom, mass_scale: float | Sequence[float], com_scale: float | Sequence[float]) -> str:
    """The boom's URDF with every body's mass and centre of mass scaled (a wrong prior model).

    The rotational inertia about the centre of mass is scaled with the mass.
    """
    nb = boom.model.njoints - 1
    ms = np.broadcast_to(np.asarray(mass_scale, float), (nb,))
    cs = np.broadcast_to(np.asarray(com_scale, float), (nb,))
    bodies = []
    for b in range(nb):
        inert = boom.model.inertias[b + 1]
        bodies.append(
            BodyInertia(
                boom.joint_names[b],
                float(inert.mass) * float(ms[b]),
                np.array(inert.lever) * float(cs[b]),
                np.array(inert.inertia) * float(ms[b]),
            )
        )
    return urdf_with_inertials(boom, bodies)
