"""The fused (compiled) vertical IK step against the general code built from the task and limit
objects, and its strokes and J_c against the boom's eye frames and finite differences."""

from __future__ import annotations

import numpy as np
import pytest

import breaker
from breaker.kinematics import QpIK
from breaker.kinematics.fused_step import FusedVertical
from breaker.model import Boom, boom_names, default_site

BOOMS = list(boom_names())
_BOOMS: dict[str, Boom] = {}


def boom(name: str) -> Boom:
    if name not in _BOOMS:
        _BOOMS[name] = breaker.load_boom(name)
    return _BOOMS[name]


def pair(b: Boom, **kw: object) -> tuple[QpIK, QpIK]:
    """The same IK fused and general."""
    fused = QpIK.vertical(b, fused=True, **kw)  # type: ignore[arg-type]
    general = QpIK.vertical(b, fused=False, **kw)  # type: ignore[arg-type]
    assert fused._fused is not None and general._fused is None
    return fused, general


def random_q(b: Boom, rng: np.random.Generator, margin: float = 0.0) -> np.ndarray:
    span = b.q_upper - b.q_lower
    return b.q_lower - margin * span + rng.uniform(0, 1, b.nq) * (1 + 2 * margin) * span


@pytest.mark.parametrize("name", BOOMS)
@pytest.mark.parametrize("rate", [False, True])
def test_fused_steps_equal_the_general_ones(name: str, rate: bool) -> None:
    """Random starts (some outside the joint limits, some below the floor) and targets: the
    same status and step, to the rounding of the sums in H."""
    b = boom(name)
    site = default_site(name)
    flow = 2e-3 if rate else None
    fused, general = pair(b, floor_z=site.floor_z_m, pump_flow_m3_s=flow)
    rng = np.random.default_rng(7)
    statuses = set()
    for k in range(150):
        q = random_q(b, rng, margin=0.05 if k % 5 == 0 else 0.0)
        target = b.tool_position(random_q(b, rng))
        for dt in (0.01, 0.2):
            a = fused.step(q, dt, target)
            g = general.step(q, dt, target)
            assert a.status == g.status
            np.testing.assert_allclose(a.q_next, g.q_next, rtol=0, atol=1e-9)
            np.testing.assert_allclose(a.dq, a.q_next - q, rtol=0, atol=1e-15)
            statuses.add(a.status)
    assert {"ok", "recovering"} <= statuses


@pytest.mark.parametrize("name", BOOMS)
def test_fused_qp_equals_the_general_qp(name: str) -> None:
    """H, c, the box, G and h of one cycle against the general code's."""
    b = boom(name)
    fused, general = pair(b, floor_z=default_site(name).floor_z_m, pump_flow_m3_s=2e-3)
    fv = fused._fused
    assert fv is not None
    rng = np.random.default_rng(3)
    for _ in range(20):
        q = random_q(b, rng)
        target = b.tool_position(random_q(b, rng))
        fused.position.set_target(target)  # type: ignore[union-attr]
        general.position.set_target(target)  # type: ignore[union-attr]
        violated, h_min = fv.assemble(q, 0.05)
        H, c, lb, ub, g_violated, G, h, _ = general._assemble(general.configuration(q), 0.05)
        assert violated == g_violated is False
        np.testing.assert_allclose(fv.H, H, rtol=1e-12, atol=1e-12 * np.abs(H).max())
        np.testing.assert_allclose(fv.f, c, rtol=1e-12, atol=1e-12 * np.abs(c).max())
        G_f, h_f = fv.rows()
        assert lb is not None and ub is not None
        np.testing.assert_array_equal(fv.lb, lb)
        np.testing.assert_array_equal(fv.ub, ub)
        np.testing.assert_array_equal(h_f, h)
        np.testing.assert_array_equal(G_f, G)
        assert h_min == min(h)


@pytest.mark.parametrize("name", BOOMS)
def test_fused_strokes_against_eye_frames_and_finite_differences(name: str) -> None:
    """The kernel's law of cosines: strokes equal the eye-frame lengths, J_c their central
    differences."""
    b = boom(name)
    ik = QpIK.vertical(b)
    fv = ik._fused
    assert fv is not None
    rng = np.random.default_rng(5)
    for _ in range(10):
        q = random_q(b, rng)
        fv.assemble(q, 0.01)
        np.testing.assert_allclose(fv._c, b.strokes(q), rtol=0, atol=1e-12)
        fd = np.empty((len(b.actuators), b.nq))
        for j in range(b.nq):
            e = np.zeros(b.nq)
            e[j] = 1e-6
            fd[:, j] = (b.strokes(q + e) - b.strokes(q - e)) / 2e-6
        np.testing.assert_allclose(fv._jc, fd, rtol=0, atol=1e-7)


def test_floor_switched_off_and_limits_off_fall_back() -> None:
    """The floor may be switched off on the fused path; switching any other limit off leaves
    the step to the general code, with the same result."""
    name = "x88_540r"
    b = boom(name)
    site = default_site(name)
    fused, general = pair(b, floor_z=site.floor_z_m)
    q = np.array(site.standby_q)
    target = site.cell_target(23, site.floor_z_m - 0.5)  # below the floor
    for off in (fused.floor, general.floor):
        assert off is not None
        off.active = False
    a, g = fused.step(q, 0.5, target), general.step(q, 0.5, target)
    np.testing.assert_allclose(a.q_next, g.q_next, rtol=0, atol=1e-9)
    assert fused._fused is not None and fused._fused.usable()
    fused.limits[1].active = general.limits[1].active = False  # the stroke limit
    assert not fused._fused.usable()
    a, g = fused.step(q, 0.5, target), general.step(q, 0.5, target)
    np.testing.assert_array_equal(a.q_next, g.q_next)


def test_custom_problems_are_not_fused() -> None:
    """Only the standard task and limit lists are fused."""
    b = boom("x88_540r")
    ik = QpIK.vertical(b)
    assert FusedVertical.make(QpIK(b, ik.tasks[:2], ik.limits)) is None
    assert FusedVertical.make(QpIK(b, ik.tasks, ik.limits[::-1])) is None
    assert FusedVertical.make(QpIK(b, ik.tasks, ik.limits)) is not None
