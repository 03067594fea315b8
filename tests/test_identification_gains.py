"""The gains identification runs track and hold with: any boom, any number of actuators, scaled."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pytest

import breaker
from breaker.control.filtered_p import THESIS_GAIN, THESIS_TAU, gains_from_boom
from breaker.errors import BreakerError, IdentificationError, InvalidParameter
from breaker.identification.excitation import FourierTrajectory
from breaker.identification.experiment import ExcitationController, tracking_gains
from breaker.identification.force_check import check_force_estimates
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


def test_tracking_gains_on_every_boom(boom: breaker.Boom) -> None:
    """One gain per actuator; thesis Table 4.1 by joint on a four-joint boom, the boom's own gains
    otherwise; ``gain_scale`` multiplies either, and never the time constants."""
    base = tracking_gains(boom)
    assert len(base.gain) == len(boom.actuators) == len(base.tau)
    if boom.nq == len(THESIS_GAIN):
        joint = [a.index for a in boom.actuators]
        assert base.gain == pytest.approx([2.0 * THESIS_GAIN[i] for i in joint])
        assert base.tau == pytest.approx([THESIS_TAU[i] for i in joint])
    else:
        own = gains_from_boom(boom)
        assert base.gain == pytest.approx(own.gain) and base.tau == pytest.approx(own.tau)
    scaled = tracking_gains(boom, 0.7)
    ratio = 0.7 if boom.nq != len(THESIS_GAIN) else 0.35  # 0.7 on the table against the default 2
    assert np.asarray(scaled.gain) == pytest.approx(ratio * np.asarray(base.gain))
    assert scaled.tau == pytest.approx(base.tau)
    q0 = 0.5 * (boom.q_lower + boom.q_upper)
    still = FourierTrajectory(20.0, q0, np.zeros((boom.nq, 1)), np.zeros((boom.nq, 1)))
    ctrl = ExcitationController(boom, still, gain_scale=0.7)
    assert ctrl.actuator.filter.gains.gain == pytest.approx(scaled.gain)


def test_force_check_holds_a_boom_of_any_actuator_count(boom: breaker.Boom) -> None:
    """Every boom, five actuators too (twin lift cylinders, a side-tilt), is held and its estimate
    compared; the model is the plant, so the estimate meets the applied force."""
    name = boom.name
    q = 0.5 * (boom.q_lower + boom.q_upper)
    force = np.array([0.0, 0.0, 5000.0])
    try:
        out = check_force_estimates(boom, {"model": boom}, [q], [force], SimConfig(ideal_sensors=True), settle_s=1.5, hold_s=0.5)
    except BreakerError as err:  # pragma: no cover - the failure names what broke
        pytest.fail(f"force check refused {name}: {err}")
    assert out.samples == 50
    assert out.rms_norm["model"] < 0.1 * float(np.linalg.norm(force))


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
