"""The gains identification runs track and hold with: any boom, any number of actuators, scaled."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pytest

import breaker
from breaker.control.filtered_p import gains_from_boom
from breaker.control.gain_design import DesignRules, design_gains, margins
from breaker.errors import BreakerError, IdentificationError, InvalidParameter
from breaker.identification.excitation import FourierTrajectory
from breaker.identification.experiment import ExcitationController, tracking_gains
from breaker.identification.force_check import check_force_estimates
from breaker.model.task_inverse import task_right_inverse
from breaker.plants.sim import SimConfig
from tests.conftest import urdf_file


def urdf_gains(name: str) -> dict[str, tuple[float, float]]:
    """Each actuator's ``<breaker:position_control gain tau>`` read with the standard library."""
    out = {}
    for el in ET.parse(urdf_file(name)).getroot().iter():
        if el.tag.endswith("actuator") and el.get("name"):
            for child in el:
                if child.tag.endswith("position_control"):
                    out[el.get("name", "")] = (float(child.get("gain", "nan")), float(child.get("tau", "nan")))
    return out


def test_the_urdf_gains_are_scaled(boom: breaker.Boom) -> None:
    table = urdf_gains(boom.name)
    for scale in (0.5, 1.0, 3.0):
        g = gains_from_boom(boom, scale)
        for k, act in enumerate(boom.actuators):
            if act.name in table:  # the URDF's gain, scaled; its time constant, not
                assert g.gain[k] == pytest.approx(scale * table[act.name][0])
                assert g.tau[k] == pytest.approx(table[act.name][1])


@pytest.mark.parametrize("scale", [0.0, -1.0, float("nan"), float("inf")])
def test_a_bad_gain_scale_is_refused(reference_boom: breaker.Boom, scale: float) -> None:
    with pytest.raises(InvalidParameter, match="gain_scale"):
        gains_from_boom(reference_boom, scale)
    with pytest.raises(IdentificationError, match="gain_scale"):
        tracking_gains(reference_boom, scale)


def test_tracking_gains_keep_the_design_margins_on_every_boom(boom: breaker.Boom) -> None:
    """Each channel's loop ``K / (s (tau s + 1)) H_h H_v e^{-s T_d}`` with the tracking gains, at
    that channel's own lowest hydraulic frequency, meets the design rules' gain and phase margins
    (:func:`margins`, a closed form of the loop); thesis Table 4.1 (or twice it), tuned on the
    thesis boom, would not on a boom with a lower frequency. ``gain_scale`` multiplies the gains
    (and so divides the gain margin), never the time constants."""
    rules = DesignRules()
    design = design_gains(boom, rules)
    base = tracking_gains(boom)
    assert len(base.gain) == len(boom.actuators) == len(base.tau)
    h = boom.hydraulics
    for k, ch in enumerate(design.channels):
        valve = h.actuators[k].valve
        args = (base.tau[k], ch.omega_h_min, ch.zeta_h, valve.bandwidth, valve.damping, 1.5 * rules.dt)
        gm, pm, _ = margins(base.gain[k], *args)
        assert gm >= 0.98 * rules.gain_margin, (ch.actuator, gm)  # the URDF's gains are rounded
        assert pm >= rules.phase_margin_deg - 1.0, (ch.actuator, pm)
        assert 2.0 - 1e-3 <= base.tau[k] * design.omega_h_min <= 3.0 + 1e-3, (ch.actuator, base.tau[k])  # Eq. 4.1 (rounded)
        gm_scaled, _, _ = margins(0.7 * base.gain[k], *args)
        assert gm_scaled == pytest.approx(gm / 0.7, rel=1e-3)
    scaled = tracking_gains(boom, 0.7)
    assert np.asarray(scaled.gain) == pytest.approx(0.7 * np.asarray(base.gain))
    assert scaled.tau == pytest.approx(base.tau)
    q0 = 0.5 * (boom.q_lower + boom.q_upper)
    still = FourierTrajectory(20.0, q0, np.zeros((boom.nq, 1)), np.zeros((boom.nq, 1)))
    ctrl = ExcitationController(boom, still, gain_scale=0.7)
    assert ctrl.actuator.filter.gains.gain == pytest.approx(scaled.gain)


def friction_bound(boom: breaker.Boom, q: np.ndarray) -> np.ndarray:
    """The largest error Eq. 3.3 can make on a held boom from seal and motor friction alone (N, N m
    per task axis): each actuator's static friction, of either sign, mapped through
    ``J_task^-T J_c^T`` (the estimator's own map, which knows no friction)."""
    s = boom.state(q)
    j_inv = task_right_inverse(boom, s) if s.J_task.shape[0] != s.J_task.shape[1] else np.linalg.inv(s.J_task)
    static = np.array([a.friction.static for a in boom.hydraulics.actuators])
    return np.asarray(np.abs(j_inv.T @ s.J_c.T) @ static)


def test_force_check_holds_a_boom_of_any_actuator_count(boom: breaker.Boom) -> None:
    """Every boom, five actuators too (twin lift cylinders, a side-tilt), is held with its own
    gains and its estimate compared; the model is the plant, so what is left is the friction the
    stiction holds, within its closed-form bound on each axis."""
    name = boom.name
    q = 0.5 * (boom.q_lower + boom.q_upper)
    force = np.array([0.0, 0.0, 5000.0])
    try:
        out = check_force_estimates(boom, {"model": boom}, [q], [force], SimConfig(ideal_sensors=True), settle_s=1.5, hold_s=0.5)
    except BreakerError as err:  # pragma: no cover - the failure names what broke
        pytest.fail(f"force check refused {name}: {err}")
    assert out.samples == 50
    bound = friction_bound(boom, q)
    rms = np.asarray(out.rms["model"])
    assert rms.shape == (3,) and np.all(rms <= bound[:3] + 1.0), (rms, bound)


def test_the_sequence_takes_gain_scale_on_a_boom_with_urdf_gains() -> None:
    """``SequenceConfig.gain_scale`` reaches the actuator loop of a shipped boom, whose URDF gives
    every gain (it used to scale only the designed gains an URDF lacks, i.e. nothing)."""
    from breaker.control.sequence import SequenceConfig
    from breaker.control.sequence.assembly import assemble
    from breaker.model.site import default_site

    boom = breaker.load_boom("ql_twin")
    table = urdf_gains(boom.name)
    parts = assemble(boom, default_site(boom.name), SequenceConfig(gain_scale=0.5, check_stability=False))
    assert parts.gains.gain == pytest.approx([0.5 * table[a.name][0] for a in boom.actuators])
    assert parts.gains.tau == pytest.approx([table[a.name][1] for a in boom.actuators])
