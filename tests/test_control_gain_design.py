"""Gains designed from the URDF: margins against closed forms, the thesis' numbers, tune --write."""

from __future__ import annotations

import math
import shutil
from pathlib import Path

import numpy as np
import pytest

from breaker.cli import main
from breaker.control.filtered_p import gains_from_boom
from breaker.control.gain_design import DesignRules, design_gains, margins
from breaker.errors import InvalidParameter
from breaker.model import Boom, boom_names, load_boom, urdf_path

#: Thesis 4.2: the largest period of oscillation 0.7 s, "a minimum frequency of 8,9760 rad/s".
THESIS_OMEGA_H_MIN = 8.976


@pytest.mark.parametrize(("gain", "tau"), [(0.5, 0.2228), (2.0, 0.3), (5.0, 0.05)])
def test_margins_of_the_bare_filtered_loop_match_the_closed_form(gain: float, tau: float) -> None:
    """K / (s (tau s + 1)): |L| = 1 at w_c^2 = (sqrt(1 + 4 tau^2 K^2) - 1) / (2 tau^2), PM = 90 - atan(tau w_c)."""
    gm, pm, wc = margins(gain, tau, 1e6, 1.0, 1e6, 1.0, 0.0)
    wc_exact = math.sqrt((math.sqrt(1.0 + 4.0 * tau**2 * gain**2) - 1.0) / (2.0 * tau**2))
    assert wc == pytest.approx(wc_exact, rel=1e-3)
    assert pm == pytest.approx(90.0 - math.degrees(math.atan(tau * wc_exact)), abs=0.05)
    assert gm > 1e3  # the phase never reaches -180 deg without resonance or delay


def test_gain_margin_at_a_lightly_damped_resonance_matches_the_phase_crossover() -> None:
    """Phase -90 - atan(tau w) - atan2(2 zeta w_h w, w_h^2 - w^2) = -180 deg solved by root finding;
    the gain margin is 1 / |L| there."""
    from scipy.optimize import brentq

    k, tau, w_h, zeta = 0.3, 0.25, 9.0, 0.02

    def excess(w: float) -> float:
        return math.pi / 2 - math.atan(tau * w) - math.atan2(2 * zeta * w_h * w, w_h**2 - w**2)

    w180 = brentq(excess, 0.1, w_h * 1.5)
    mag = k / (w180 * math.hypot(1.0, tau * w180)) * w_h**2 / math.hypot(w_h**2 - w180**2, 2 * zeta * w_h * w180)
    gm, _, _ = margins(k, tau, w_h, zeta, 1e6, 1.0, 0.0)
    assert gm == pytest.approx(1.0 / mag, rel=2e-3)


@pytest.mark.parametrize("name", boom_names())
def test_design_keeps_the_margins_and_the_thesis_filter_rule(name: str) -> None:
    boom = load_boom(name)
    rules = DesignRules()
    d = design_gains(boom, rules)
    for ch in d.channels:
        assert ch.tau == pytest.approx(rules.filter_factor / d.omega_h_min, rel=1e-3)  # thesis Eq. 4.1
        assert ch.gain_margin >= rules.gain_margin * 0.99
        assert ch.phase_margin_deg >= rules.phase_margin_deg - 0.5
        # one of the two margins binds: the gain is the largest allowed (up to the 5 % step)
        assert ch.gain_margin <= rules.gain_margin * 1.06 or ch.phase_margin_deg <= rules.phase_margin_deg + 3.0
    # the reflected inertia of the slew motor is M_11 / gear^2 at the posture found
    slew = d.channels[0]
    gear = boom.description.actuators[0].gear_ratio
    assert slew.mass == pytest.approx(boom.mass_matrix(np.array(slew.q_at_min))[0, 0] / gear**2, rel=1e-9)


def test_reference_boom_lowest_frequency_is_near_the_thesis_measurement() -> None:
    d = design_gains(load_boom("x88_540r"))
    assert d.omega_h_min == pytest.approx(THESIS_OMEGA_H_MIN, rel=0.10)
    assert d.channels[0].omega_h_min == d.omega_h_min  # the slew, as the thesis found


def test_rules_are_validated() -> None:
    with pytest.raises(InvalidParameter, match="filter_factor"):
        DesignRules(filter_factor=4.0)
    with pytest.raises(InvalidParameter, match="gain_margin"):
        DesignRules(gain_margin=-1.0)


def test_tune_writes_the_design_into_the_urdf(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    src = urdf_path("mc_compact")
    for f in (src, src.parent / "breaker_canopen.dbc"):
        shutil.copy(f, tmp_path / f.name)
    path = tmp_path / src.name
    text = path.read_text().replace('gain="', 'gain="9')  # wrong gains everywhere
    path.write_text(text)
    assert main(["tune", str(path), "--site", str(src.parent.parent / "sites" / "mc_compact.toml"), "--write"]) == 0
    out = capsys.readouterr().out
    assert "gain margin" in out and "impedance Z" in out and "wrote" in out
    assert "break release at the feed force 16 kN" in out and "tool swing 11 " in out  # the site's feed
    written = gains_from_boom(Boom.from_urdf(path))
    assert written.gain == pytest.approx(design_gains(Boom.from_urdf(path)).gains.gain, abs=5e-4)
    assert path.read_text().count("<breaker:position_control") == 4  # replaced, not added
