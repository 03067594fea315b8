"""Several actuators on one joint: ``ql_twin``'s lift cylinders, each on its own valve."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given

import breaker
from breaker.control.gain_design import design_gains
from breaker.control.stability import hydraulic_stiffness
from breaker.errors import ModelError
from breaker.plants.sim import SimConfig, Simulator
from breaker.signals import Command
from tests.conftest import BOOMS, unit_cube, urdf_file, within_limits

TWIN_BOOMS = [n for n in BOOMS if len(breaker.load_boom(n).actuators) > breaker.load_boom(n).nq]


def _twins(boom: breaker.Boom) -> list[int]:
    joints = [a.joint for a in boom.actuators]
    return [k for k, j in enumerate(joints) if joints.count(j) > 1]


@pytest.mark.parametrize("name", TWIN_BOOMS)
@given(u=unit_cube(4))
def test_twins_share_the_joint_torque_equally(name: str, u: np.ndarray) -> None:
    """Mirror-image twins have equal J_c rows; the least-norm forces give each tau / (2 J)."""
    boom = breaker.load_boom(name)
    q = within_limits(boom, u)
    left, right = _twins(boom)
    jc = boom.actuator_jacobian(q)
    np.testing.assert_allclose(jc[left], jc[right], atol=1e-12)
    i = boom.actuators[left].index
    tau = boom.gravity(q)
    f = boom.actuator_forces(q, tau)
    assert f[left] == pytest.approx(tau[i] / (2 * jc[left, i]), rel=1e-9)
    assert f[right] == pytest.approx(f[left], rel=1e-9)
    assert boom.summary(q)["posture"]["holding_force"][left] == pytest.approx(f[left], rel=1e-9)


@pytest.mark.parametrize("name", TWIN_BOOMS)
def test_designed_twin_frequency_is_the_joint_driven_by_both(name: str) -> None:
    """Reference: the twins merged into one actuator of the summed stiffness (a square J_c), its
    inertia the diagonal of J_c^-T M J_c^-1."""
    boom = breaker.load_boom(name)
    design = design_gains(boom)
    left, right = _twins(boom)
    ch = design.channels[left]
    assert design.channels[right].omega_h_min == pytest.approx(ch.omega_h_min, rel=1e-9)
    q = np.array(ch.q_at_min)
    s = boom.state(q)
    kh = hydraulic_stiffness(boom, s.strokes, boom.hydraulics)
    keep = [k for k in range(len(boom.actuators)) if k != right]
    jc = s.J_c[keep]
    k_merged = kh[keep].copy()
    row = keep.index(left)
    k_merged[row] = kh[left] + kh[right]
    jci = np.linalg.inv(jc)
    m = np.diag(jci.T @ s.mass_matrix @ jci)
    assert ch.omega_h_min == pytest.approx(math.sqrt(k_merged[row] / m[row]), rel=1e-9)


@pytest.mark.parametrize("name", TWIN_BOOMS)
def test_the_simulator_holds_a_twin_boom_with_equal_twin_pressures(name: str) -> None:
    boom = breaker.load_boom(name)
    cfg = SimConfig(friction=False, leakage=False, ideal_sensors=True, grid=False)
    sim = Simulator(boom, cfg)
    left, right = _twins(boom)
    q0 = sim.truth.q.copy()
    sim.write(Command(np.zeros(len(boom.actuators)), enable=True))
    for _ in range(100):
        sim.advance()
    t = sim.truth
    assert t.p1[left] == pytest.approx(t.p1[right], rel=1e-9)
    assert t.p2[left] == pytest.approx(t.p2[right], rel=1e-9)
    # each twin carries half the lift's gravity torque
    i = boom.actuators[left].index
    jc = boom.actuator_jacobian(t.q)
    tau_lift = t.actuator_forces[left] * jc[left, i] + t.actuator_forces[right] * jc[right, i]
    assert tau_lift == pytest.approx(boom.gravity(t.q)[i], rel=1e-3)
    assert np.max(np.abs(t.q - q0)) < 1e-4


def test_an_actuator_on_no_moving_joint_is_still_refused() -> None:
    text = urdf_file(TWIN_BOOMS[0]).read_text().replace(
        'name="lift_cylinder_right" kind="cylinder" joint="lift"', 'name="lift_cylinder_right" kind="cylinder" joint="tool"'
    )
    with pytest.raises(ModelError, match=r"actuator 'lift_cylinder_right'.*moving joint"):
        breaker.Boom.from_xml(text)
