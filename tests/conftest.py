"""Shared fixtures: every shipped boom, random configurations within limits."""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import settings
from hypothesis import strategies as st

import breaker
from breaker.model import boom_names

settings.register_profile("default", max_examples=40, deadline=None)
settings.load_profile("default")

BOOMS = boom_names()
ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="session", params=BOOMS)
def boom_name(request: pytest.FixtureRequest) -> str:
    return str(request.param)


@pytest.fixture(scope="session")
def boom(boom_name: str) -> breaker.Boom:
    return breaker.load_boom(boom_name)


@pytest.fixture(scope="session")
def reference_boom() -> breaker.Boom:
    return breaker.load_boom("x88_540r")


def urdf_file(name: str) -> Path:
    return ROOT / "urdf" / f"{name}.urdf"


def unit_cube(n: int) -> st.SearchStrategy[np.ndarray]:
    """Points of [0, 1]^n."""
    return st.lists(st.floats(0.0, 1.0), min_size=n, max_size=n).map(np.array)


#: Dimension of the unit-cube points drawn for configurations (cut to a boom's joints).
MAX_JOINTS = 6


def within_limits(boom: breaker.Boom, u: np.ndarray) -> np.ndarray:
    """Map a point of the unit cube (its first ``nq`` coordinates) to a configuration inside the
    joint limits."""
    return boom.q_lower + np.asarray(u)[: boom.nq] * (boom.q_upper - boom.q_lower)


class Xml:
    """Independent read of a URDF's numbers with the standard library (not our reader)."""

    NS = "{https://github.com/breaker-boom/breaker/urdf/1}"

    def __init__(self, name: str):
        self.root = ET.parse(urdf_file(name)).getroot()

    def joint_origin(self, joint: str) -> np.ndarray:
        el = self.root.find(f"joint[@name='{joint}']/origin")
        assert el is not None
        return np.array([float(x) for x in el.get("xyz", "0 0 0").split()])

    def link_mass(self, link: str) -> float:
        el = self.root.find(f"link[@name='{link}']/inertial/mass")
        assert el is not None
        return float(el.get("value", "nan"))

    def link_com(self, link: str) -> np.ndarray:
        el = self.root.find(f"link[@name='{link}']/inertial/origin")
        assert el is not None
        return np.array([float(x) for x in el.get("xyz", "0 0 0").split()])

    def link_izz(self, link: str) -> float:
        el = self.root.find(f"link[@name='{link}']/inertial/inertia")
        assert el is not None
        return float(el.get("izz", "nan"))

    def child(self, joint: str) -> str:
        el = self.root.find(f"joint[@name='{joint}']/child")
        assert el is not None
        return str(el.get("link"))

    def actuator(self, name: str) -> ET.Element:
        el = self.root.find(f"{self.NS}actuator[@name='{name}']")
        assert el is not None
        return el

    def plain(self) -> bool:
        """True for plain URDF frames (no joint origin rotated), False for the DH layout."""
        for el in self.root.findall("joint/origin"):
            if any(float(x) != 0.0 for x in el.get("rpy", "0 0 0").split()):
                return False
        return True

    def dh(self) -> dict[str, float]:
        """L1, d1, L2, L3, L4, L6 of the thesis' Table 2.1 from the joint origins, and ``phi0``,
        the pitch at zero joint angles (phi = theta2 + theta3 + theta4 + phi0).

        DH-layout files (thesis Table 2.1) have phi0 = 0 and the tool offset along x4, y4. In a
        file with plain frames (every link frame parallel to the base at zero angles, joints
        about -Y) the tool frame is parallel to the hammer's, so the pitch at zero angles is the
        tool axis' angle in the x-z plane less pi/2, and (L4, L6) is the tool offset (x, z)
        turned by -phi0.
        """
        lift = self.joint_origin("lift")
        tool = self.joint_origin("tool")
        d1 = self.joint_origin("slew")[2] + lift[2]
        if not self.plain():
            return {"L1": -lift[0], "d1": d1, "L2": self.joint_origin("tilt")[0],
                    "L3": self.joint_origin("breaker")[0], "L4": tool[0], "L6": tool[1], "phi0": 0.0}
        el = self.root.find(f"{self.NS}tool")
        assert el is not None
        axis = [float(x) for x in str(el.get("axis")).split()]
        phi0 = math.atan2(axis[2], axis[0]) - 0.5 * math.pi
        tx, tz = tool[0], tool[2]
        return {
            "L1": -lift[0],
            "d1": d1,
            "L2": self.joint_origin("tilt")[0],
            "L3": self.joint_origin("breaker")[0],
            "L4": tx * math.cos(phi0) + tz * math.sin(phi0),
            "L6": -tx * math.sin(phi0) + tz * math.cos(phi0),
            "phi0": phi0,
        }


def yourdfpy_link_frames(robot: Any, q: np.ndarray) -> dict[str, np.ndarray]:
    """Every link's world pose (4x4) at ``q`` from yourdfpy's own joint transforms composed along
    the tree (an independent reference for our Pinocchio model; yourdfpy's scene graph caches
    transforms and does not always see small configuration steps, so it is not used)."""
    values = dict(zip(robot.actuated_joint_names, q, strict=True))
    world = {robot.base_link: np.eye(4)}
    pending = list(robot.robot.joints)
    while pending:
        joint = pending.pop(0)
        if joint.parent not in world:
            pending.append(joint)
            continue
        matrix, _ = robot._forward_kinematics_joint(joint, q=values.get(joint.name, 0.0))
        world[joint.child] = world[joint.parent] @ matrix
    return world

