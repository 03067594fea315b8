"""Force estimation, thesis Eq. 3.3, against Pinocchio's RNEA with an external force at the tool."""

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from breaker.control.force_estimator import ForceEstimator
from breaker.errors import InvalidParameter
from breaker.model import boom_names, load_boom

BOOMS = {name: load_boom(name) for name in boom_names()}


def _pressures_for(boom, q, force, a=None):
    """Chamber pressures that hold the boom at q (accelerating at a) with ``force`` on the tool.

    The joint torques come from Pinocchio's RNEA with the force applied at the tool frame
    (an engine independent of the estimator's Jacobians); p2 is an arbitrary back pressure.
    """
    model = boom.model
    data = model.createData()
    v = np.zeros(boom.nq)
    a = np.zeros(boom.nq) if a is None else a
    pin.framesForwardKinematics(model, data, q)
    frame = model.frames[boom.tool_frame]
    joint = frame.parentJoint
    # the force at the tool tip, expressed in the parent joint's local frame
    oMi = data.oMi[joint]
    p_tool = data.oMf[boom.tool_frame].translation
    f_world = pin.Force(force, np.cross(p_tool - oMi.translation, force))  # about the joint origin, world axes
    f_local = pin.Force(oMi.rotation.T @ f_world.linear, oMi.rotation.T @ f_world.angular)
    fext = [pin.Force.Zero() for _ in range(model.njoints)]
    fext[joint] = f_local
    tau = pin.rnea(model, data, q, v, a, fext)
    jc = boom.actuator_jacobian(q)
    f_act = np.linalg.lstsq(jc.T, tau, rcond=None)[0]  # exact; least-norm when twins share a joint
    p2 = np.full(len(f_act), 3e6)
    p1 = (f_act + p2 * boom.area_2) / boom.area_1
    return p1, p2


def _random_q(boom, u):
    return boom.q_lower + (0.1 + 0.8 * np.asarray(u)[: boom.nq]) * (boom.q_upper - boom.q_lower)


@pytest.mark.parametrize("name", sorted(BOOMS))
@settings(max_examples=25, deadline=None)
@given(
    u=st.lists(st.floats(0, 1), min_size=6, max_size=6),  # cut to the boom's joints
    fz=st.floats(-5e4, 5e4),
    fxy=st.lists(st.floats(-1e4, 1e4), min_size=2, max_size=2),
)
def test_recovers_injected_tool_force(name, u, fz, fxy):
    boom = BOOMS[name]
    q = _random_q(boom, u)
    force = np.array([fxy[0], fxy[1], fz])
    p1, p2 = _pressures_for(boom, q, force)
    est = ForceEstimator(boom, 0.01, cutoff_hz=None).update(boom.state(q), p1, p2)
    scale = max(np.linalg.norm(force), 1e3)
    assert np.allclose(est[:3], force, atol=1e-6 * scale)
    assert abs(est[3]) < 1e-6 * scale  # a pure force at the tip has no pitch moment


@pytest.mark.parametrize("name", sorted(BOOMS))
def test_inertial_term(name):
    boom = BOOMS[name]
    q = boom.neutral()
    a = np.array([0.05, -0.1, 0.08, 0.1, -0.07, 0.06])[: boom.nq]
    force = np.array([0.0, 0.0, 2e4])
    p1, p2 = _pressures_for(boom, q, force, a)
    s = boom.state(q)
    with_inertia = ForceEstimator(boom, 0.01, cutoff_hz=None, inertia=True).update(s, p1, p2, a)
    without = ForceEstimator(boom, 0.01, cutoff_hz=None).update(s, p1, p2)
    assert np.allclose(with_inertia[:3], force, atol=1e-3)
    assert not np.allclose(without[:3], force, atol=100.0)


def test_low_pass_converges_and_attenuates():
    boom = BOOMS["x88_540r"]
    q = boom.neutral()
    s = boom.state(q)
    p1, p2 = _pressures_for(boom, q, np.array([0.0, 0.0, 3e4]))
    est = ForceEstimator(boom, 0.01, cutoff_hz=2.0)
    est.update(s, *_pressures_for(boom, q, np.zeros(3)))
    first = est.update(s, p1, p2)[2]
    for _ in range(200):
        last = est.update(s, p1, p2)[2]
    assert 0.0 < first < 0.2 * 3e4  # a step is smoothed
    assert last == pytest.approx(3e4, rel=1e-6)


def test_bad_cutoff():
    with pytest.raises(InvalidParameter, match="cutoff_hz"):
        ForceEstimator(BOOMS["x88_540r"], 0.01, cutoff_hz=80.0)
