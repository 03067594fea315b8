"""Shared fixtures: both shipped booms, random configurations within limits."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from hypothesis import settings
from hypothesis import strategies as st

import breaker

settings.register_profile("default", max_examples=40, deadline=None)
settings.load_profile("default")

BOOMS = ("x88_540r", "mc_compact")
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


def within_limits(boom: breaker.Boom, u: np.ndarray) -> np.ndarray:
    """Map a point of the unit cube to a configuration inside the joint limits."""
    return boom.q_lower + u * (boom.q_upper - boom.q_lower)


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

    def dh(self) -> dict[str, float]:
        """L1, d1, L2, L3, L4, L6 of the thesis' Table 2.1 from the joint origins."""
        lift = self.joint_origin("lift")
        tool = self.joint_origin("tool")
        return {
            "L1": -lift[0],
            "d1": lift[2],
            "L2": self.joint_origin("tilt")[0],
            "L3": self.joint_origin("breaker")[0],
            "L4": tool[0],
            "L6": tool[1],
        }
