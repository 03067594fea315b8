"""A cylinder driving its joint through a four-bar (``<breaker:linkage>``, ``ql_twin``'s hammer).

References independent of ``breaker.model.linkage``: the loop closure solved numerically by
scipy for the joint angle and the rocker angle given the stroke (another parameterisation
than the model's circle intersection), read from the URDF with the standard library; finite
differences; the statics of the two two-force links (rocker and coupler) for the torque.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from scipy.optimize import fsolve

import breaker
from breaker.errors import ModelError
from breaker.model import Cylinder
from tests.conftest import BOOMS, Xml, unit_cube, urdf_file, within_limits

LINKAGE_BOOMS = [n for n in BOOMS if "<breaker:linkage" in urdf_file(n).read_text()]


def _linkage_cylinders(boom: breaker.Boom) -> list[tuple[int, Cylinder]]:
    return [(k, a) for k, a in enumerate(boom.actuators) if isinstance(a, Cylinder) and a.linkage]


class Loop:
    """The four-bar in the driven joint's plane, from the URDF numbers only (the joint turns
    about z of an unrotated frame in these files: asserted)."""

    def __init__(self, name: str, actuator: str):
        xml = Xml(name)
        el = xml.actuator(actuator)
        joint = str(el.get("joint"))
        j = next(e for e in xml.root.findall("joint") if e.get("name") == joint)
        origin = j.find("origin")
        assert origin is not None and origin.get("rpy", "0 0 0").split() == ["0", "0", "0"]
        assert j.find("axis").get("xyz").split() == ["0", "0", "1"]  # type: ignore[union-attr]
        o = xml.joint_origin(joint)

        def vec(e: object, attr: str) -> np.ndarray:
            return np.array([float(x) for x in str(e.get(attr)).split()])  # type: ignore[attr-defined]

        base = next(e for e in el.findall(f"{xml.NS}eye") if e.get("end") == "base")
        lk = el.find(f"{xml.NS}linkage")
        assert lk is not None
        self.E = (vec(base, "xyz") - o)[:2]
        self.B = (vec(lk, "rocker_pivot") - o)[:2]
        self.dz = float(vec(lk, "rocker_pivot")[2] - vec(base, "xyz")[2])
        self.pin0 = vec(lk, "coupler_pin")[:2]
        self.L1 = float(str(lk.get("rocker_length")))
        self.L2 = float(str(lk.get("coupler_length")))
        self.branch = float(str(lk.get("branch", "1")))

    def D(self, theta: float) -> np.ndarray:
        c, s = math.cos(theta), math.sin(theta)
        return np.array([[c, -s], [s, c]]) @ self.pin0

    def C(self, phi: float) -> np.ndarray:
        return self.B + self.L1 * np.array([math.cos(phi), math.sin(phi)])

    def solve(self, stroke: float, theta_guess: float) -> tuple[float, float]:
        """(theta, phi) closing the loop at this stroke, started near ``theta_guess``: the
        rocker angle guessed by a scan on the URDF's branch."""
        phis = np.linspace(-math.pi, math.pi, 721)
        d = self.D(theta_guess)

        def side(p: float) -> float:
            e, r = d - self.B, self.C(p) - self.B
            return float(np.sign(e[0] * r[1] - e[1] * r[0]))

        ok = [p for p in phis if side(p) == self.branch]
        phi0 = min(ok, key=lambda p: abs(np.linalg.norm(self.C(p) - d) - self.L2))

        def residual(x: np.ndarray) -> list[float]:
            theta, phi = float(x[0]), float(x[1])
            c = self.C(phi)
            return [
                float(np.sum((c - self.E) ** 2)) + self.dz**2 - stroke**2,
                float(np.sum((c - self.D(theta)) ** 2)) - self.L2**2,
            ]

        sol = fsolve(residual, [theta_guess, phi0], xtol=1e-13)
        assert np.max(np.abs(residual(sol))) < 1e-13  # closed to rounding
        return float(sol[0]), float(sol[1])


@pytest.mark.parametrize("name", LINKAGE_BOOMS)
@given(u=unit_cube(4))
def test_stroke_and_jacobian_match_a_numerical_loop_closure(name: str, u: np.ndarray) -> None:
    """The joint angle solved from the model's stroke is the angle the stroke came from, and
    dtheta/dc from the solve at c +- h is 1 / (J_c entry)."""
    boom = breaker.load_boom(name)
    q = within_limits(boom, u)
    c = boom.strokes(q)
    jc = boom.actuator_jacobian(q)
    for k, act in _linkage_cylinders(boom):
        loop = Loop(name, act.name)
        theta = q[act.index]
        guess = float(np.clip(theta + 0.03, boom.q_lower[act.index], boom.q_upper[act.index]))
        solved, _ = loop.solve(float(c[k]), guess)
        assert solved == pytest.approx(theta, abs=1e-9)
        h = 1e-6
        up, _ = loop.solve(float(c[k]) + h, theta)
        down, _ = loop.solve(float(c[k]) - h, theta)
        assert (up - down) / (2 * h) == pytest.approx(1.0 / jc[k, act.index], rel=1e-6)
        # and the inverse the model ships agrees with the loop closure
        assert act.linkage is not None
        assert act.linkage.joint_angle(float(c[k])) == pytest.approx(theta, abs=1e-10)


@pytest.mark.parametrize("name", LINKAGE_BOOMS)
@given(u=unit_cube(4))
def test_jacobian_matches_finite_differences_over_the_joint_box(name: str, u: np.ndarray) -> None:
    boom = breaker.load_boom(name)
    q = within_limits(boom, u)
    jc = boom.actuator_jacobian(q)
    fast = boom.strokes_and_jacobian(q)[1]
    h = 1e-6
    for k, act in _linkage_cylinders(boom):
        e = np.zeros(boom.nq)
        e[act.index] = h
        fd = (boom.strokes(q + e)[k] - boom.strokes(q - e)[k]) / (2 * h)
        assert jc[k, act.index] == pytest.approx(fd, rel=1e-7, abs=1e-9)
        assert fast[k, act.index] == jc[k, act.index]
        assert np.count_nonzero(jc[k]) == 1  # the stroke depends on its own joint only


@pytest.mark.parametrize("name", LINKAGE_BOOMS)
@given(u=unit_cube(4), w=unit_cube(1))
def test_torque_by_virtual_power_equals_the_statics_of_rocker_and_coupler(
    name: str, u: np.ndarray, w: np.ndarray
) -> None:
    """tau = J_c^T f against the free-body balance: rocker and coupler each carry a force along
    their own line (two-force links), so at the rod-eye pin ``F u + R r + S n = 0`` and the
    hammer feels ``-S n`` at the coupler pin."""
    boom = breaker.load_boom(name)
    q = within_limits(boom, u)
    for k, act in _linkage_cylinders(boom):
        loop = Loop(name, act.name)
        theta = q[act.index]
        stroke = float(boom.strokes(q)[k])
        _, phi = loop.solve(stroke, theta)
        C, D = loop.C(phi), loop.D(theta)
        force = 2e5 * (2 * float(w[0]) - 1)  # N, positive pushes the rod out
        u_cyl = (C - loop.E) / stroke  # in-plane part of the unit cylinder axis
        r = (C - loop.B) / loop.L1
        n = (D - C) / loop.L2
        _, S = np.linalg.solve(np.column_stack([r, n]), -force * u_cyl)
        f_on_hammer = -S * n
        tau_statics = D[0] * f_on_hammer[1] - D[1] * f_on_hammer[0]
        f = np.zeros(len(boom.actuators))
        f[k] = force
        tau = boom.joint_torques(q, f)
        assert tau[act.index] == pytest.approx(tau_statics, rel=1e-9, abs=1e-6)
        # virtual power with the strokes' finite differences
        v = np.zeros(boom.nq)
        v[act.index] = 1.0
        h = 1e-6
        c_dot = (boom.strokes(q + h * v) - boom.strokes(q - h * v)) / (2 * h)
        assert f @ c_dot == pytest.approx(tau @ v, rel=1e-7, abs=1e-3)


def _with_linkage(**attrs: str) -> str:
    text = urdf_file(LINKAGE_BOOMS[0]).read_text()
    start = text.index("<breaker:linkage")
    end = text.index("/>", start) + 2
    old = text[start:end]
    new = old
    for key, value in attrs.items():
        i = new.index(f'{key}="')
        j = new.index('"', i + len(key) + 2)
        new = new[: i + len(key) + 2] + value + new[j:]
    return text.replace(old, new)


@pytest.mark.skipif(not LINKAGE_BOOMS, reason="no shipped boom with a linkage")
@pytest.mark.parametrize(
    ("attrs", "match"),
    [
        ({"rocker_length": "-0.4"}, "actuator 'breaker_cylinder'.*rocker_length must be positive"),
        ({"coupler_length": "x"}, "actuator 'breaker_cylinder'.*coupler_length' must be a number"),
        ({"branch": "0"}, "actuator 'breaker_cylinder'.*branch must be 1 or -1"),
        ({"coupler_length": "0.05"}, "actuator 'breaker_cylinder'.*linkage does not close"),
        ({"branch": "1"}, "actuator 'breaker_cylinder'"),  # the other assembly misses the strokes
    ],
)
def test_a_bad_linkage_is_refused_naming_the_actuator(attrs: dict[str, str], match: str) -> None:
    with pytest.raises(ModelError, match=match):
        breaker.Boom.from_xml(_with_linkage(**attrs))


@pytest.mark.skipif(not LINKAGE_BOOMS, reason="no shipped boom with a linkage")
def test_a_linkage_with_a_rod_eye_or_a_base_eye_elsewhere_is_refused() -> None:
    text = urdf_file(LINKAGE_BOOMS[0]).read_text()
    rod = '<breaker:eye end="rod" link="hammer" xyz="0 0 0"/>\n    <breaker:linkage'
    with pytest.raises(ModelError, match=r"breaker_cylinder.*no rod eye"):
        breaker.Boom.from_xml(text.replace("<breaker:linkage", rod, 1))
    moved = text.replace('<breaker:eye end="base" link="arm" xyz="0.65 0.17 0"/>',
                         '<breaker:eye end="base" link="boom" xyz="2.0 0.2 0"/>')
    assert moved != text
    with pytest.raises(ModelError, match=r"breaker_cylinder.*parent link 'arm'"):
        breaker.Boom.from_xml(moved)
