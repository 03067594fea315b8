"""Deadband compensation: the inverse valve model inverts the forward orifice model."""

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import breaker
from breaker.control.actuator_controller import ActuatorController
from breaker.control.deadband import DeadbandCompensation, ValveSpec, compensation_for
from breaker.control.filtered_p import FilteredPGains
from breaker.errors import InvalidParameter

SPECS = [
    ValveSpec(1.67e-3, 35e5, 0.20, 0.15, 0.0254, 0.0159),
    ValveSpec(1.0e-3, 35e5, 0.25, 0.20, 0.0154, 0.0090),
]
PS, PT = 210e5, 2e5


def _forward_velocity(spool, spec, p1, p2):
    """Independent forward model: spool -> velocity through the overlap and the meter-in orifice."""
    if spool >= 0:
        x = max(0.0, (spool - spec.overlap_pos) / (1 - spec.overlap_pos))
        dp = PS - p1
        return spec.nominal_flow_m3_s * x * np.sqrt(dp / spec.nominal_dp_pa) / spec.area_in_pos
    x = max(0.0, (-spool - spec.overlap_neg) / (1 - spec.overlap_neg))
    dp = PS - p2
    return -spec.nominal_flow_m3_s * x * np.sqrt(dp / spec.nominal_dp_pa) / spec.area_in_neg


@settings(max_examples=60, deadline=None)
@given(
    frac=st.floats(-0.9, 0.9),
    p1=st.floats(20e5, 150e5),
    p2=st.floats(5e5, 100e5),
)
def test_inverse_of_forward_model(frac, p1, p2):
    comp = DeadbandCompensation(SPECS, PS, PT)
    vmax_pos, vmax_neg = comp.max_velocity()
    v = np.array([frac * vmax_pos[0], frac * vmax_neg[1]]) * 0.5
    u = comp.spool(v, np.array([p1, p1]), np.array([p2, p2]))
    back = [_forward_velocity(u[i], SPECS[i], p1, p2) for i in range(2)]
    assert np.allclose(back, v, rtol=1e-9, atol=1e-12)
    for i, ui in enumerate(u):
        if v[i] != 0.0:  # always outside the deadband in the direction of motion
            assert abs(ui) >= (SPECS[i].overlap_pos if v[i] > 0 else SPECS[i].overlap_neg)


def test_saturation_and_threshold():
    comp = DeadbandCompensation(SPECS, PS, PT, pressure_scaling=False, spool_limit=0.9, threshold=0.01)
    u = comp.spool(np.array([10.0, -10.0]))
    assert np.allclose(u, [0.9, -0.9])
    assert np.allclose(comp.spool(np.array([1e-6, -1e-6])), 0.0)


def test_actuator_controller_sign_and_feedforward():
    comp = DeadbandCompensation(SPECS, PS, PT, pressure_scaling=False)
    ctl = ActuatorController(FilteredPGains.uniform(2, 1.0, 0.2), comp, 0.01, feedforward=1.0)
    u = ctl.step(np.zeros(2), np.array([0.01, -0.01]))
    assert u[0] > SPECS[0].overlap_pos and u[1] < -SPECS[1].overlap_neg
    ctl.reset()
    for _ in range(400):
        u = ctl.step(np.array([0.01, 0.0]), np.zeros(2))
    assert ctl.velocity_demand[0] == pytest.approx(0.01, rel=1e-3)


def test_bad_spec():
    with pytest.raises(InvalidParameter, match="overlap_pos"):
        ValveSpec(1e-3, 35e5, 1.0, 0.1, 0.01, 0.01)


@settings(max_examples=40, deadline=None)
@given(
    frac=st.floats(-0.9, 0.9),
    gain_ext=st.floats(0.5, 1.9),
    gain_ret=st.floats(0.5, 1.9),
    p1=st.floats(20e5, 150e5),
    p2=st.floats(5e5, 100e5),
)
def test_per_direction_flow_gains_follow_the_orifice_law(frac, gain_ext, gain_ret, p1, p2):
    """A URDF valve whose two sides pass different flows: the spool the compensation gives passes
    ``Q = g_side K_v o(u) sqrt(p_s - p_in)`` = ``A v`` on the side the motion opens (the plant's own
    valve description, :class:`~breaker.model.hydraulics.ValveParams`, as the forward model)."""
    boom = breaker.load_boom("x88_540r")
    h = boom.hydraulics
    acts = tuple(
        dataclasses.replace(a, valve=dataclasses.replace(a.valve, flow_gain_extend=gain_ext, flow_gain_retract=gain_ret))
        for a in h.actuators
    )
    comp = compensation_for(boom, dataclasses.replace(h, actuators=acts))
    plain = compensation_for(boom)
    vmax_pos, vmax_neg = plain.max_velocity()
    v = frac * 0.5 * (vmax_pos if frac >= 0 else vmax_neg)
    m = len(acts)
    pa, pb = np.full(m, p1), np.full(m, p2)
    u = comp.spool(v, pa, pb)
    for k, a in enumerate(acts):
        valve = a.valve
        dp = h.supply_pressure - (p1 if v[k] >= 0 else p2)
        q = valve.flow_gain(u[k]) * valve.flow_coefficient * valve.opening(u[k]) * math.sqrt(dp)
        area = boom.area_1[k] if v[k] >= 0 else boom.area_2[k]
        assert q == pytest.approx(area * v[k], rel=1e-9, abs=1e-15)
    vp, vn = comp.max_velocity()
    assert np.allclose(vp, gain_ext * vmax_pos) and np.allclose(vn, gain_ret * vmax_neg)


def test_bad_flow_gain():
    with pytest.raises(InvalidParameter, match="flow_gain_neg"):
        ValveSpec(1e-3, 35e5, 0.2, 0.1, 0.01, 0.01, 1.0, 0.0)
