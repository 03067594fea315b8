"""Filtered P: Table 4.1 defaults, discretisation against the exact first-order response."""

import math

import numpy as np
import pytest

from breaker.control.filtered_p import THESIS_GAIN, THESIS_TAU, FilteredP, FilteredPGains
from breaker.errors import InvalidParameter


def test_table_4_1_defaults():
    g = FilteredPGains.for_actuators(4)
    assert g.gain == (0.5, 0.7, 0.7, 0.6) == THESIS_GAIN
    assert g.tau == (0.2228,) * 4 == THESIS_TAU
    with pytest.raises(InvalidParameter, match="gain/tau"):
        FilteredPGains.for_actuators(3)


@pytest.mark.parametrize("method", ["bilinear", "zoh"])
def test_step_response_matches_first_order(method):
    dt = 0.01
    f = FilteredP(FilteredPGains(THESIS_GAIN, THESIS_TAU), dt, method)
    e = np.array([0.1, -0.2, 0.3, 1.0])
    out = np.array([f.step(e) for _ in range(200)])
    t = dt * np.arange(200) if method == "zoh" else dt * np.arange(200) + 0.5 * dt
    exact = np.outer(1 - np.exp(-t / 0.2228), np.array(THESIS_GAIN) * e)
    assert np.allclose(out, exact, atol=0.01 * np.abs(np.array(THESIS_GAIN) * e).max())
    assert np.allclose(out[-1], np.array(THESIS_GAIN) * e, rtol=1e-3)


def test_zoh_pole():
    f = FilteredP(FilteredPGains.uniform(1, 2.0, 0.5), 0.01, "zoh")
    assert -f._a1[0] == pytest.approx(math.exp(-0.01 / 0.5))


def test_bad_gains():
    with pytest.raises(InvalidParameter, match="gain"):
        FilteredPGains((0.5, -1.0), (0.2, 0.2))
    with pytest.raises(InvalidParameter, match="tau"):
        FilteredPGains((0.5,), (0.2, 0.2))


def test_gains_from_the_urdf():
    import re

    from breaker.control.filtered_p import gains_from_boom
    from breaker.control.gain_design import design_gains
    from breaker.errors import ModelError
    from breaker.model import Boom, urdf_path

    shipped = urdf_path("mc_compact").read_text()
    xml = re.sub(r"\s*<!-- designed by `breaker tune`[^>]*-->\s*<breaker:position_control[^>]*/>", "", shipped)
    assert "position_control" not in xml
    designed = design_gains(Boom.from_xml(xml)).gains
    assert gains_from_boom(Boom.from_xml(xml), 2.0).gain == tuple(2.0 * k for k in designed.gain)
    tagged = xml.replace(
        '<breaker:stroke min="1.00"',
        '<breaker:position_control gain="1.9" tau="0.3"/>\n    <breaker:stroke min="1.00"',
        1,
    )
    assert tagged != xml
    g = gains_from_boom(Boom.from_xml(tagged), 2.0)
    assert g.gain[1] == pytest.approx(2.0 * 1.9) and g.tau[1] == 0.3  # the scale applies to the URDF's gain too
    assert g.gain[0] == 2.0 * designed.gain[0] and g.tau[0] == designed.tau[0]
    bad = tagged.replace('gain="1.9"', 'gain="-1"')
    with pytest.raises(ModelError, match="position_control"):
        gains_from_boom(Boom.from_xml(bad))
