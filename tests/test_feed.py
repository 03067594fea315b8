"""The feed force's filters and design: the blow notch, the integral gate, the designed feed.

References are closed forms: the Tustin first-order filter's gain at the blow frequency, a
notch's zero, a ramp's slope, the release swing's linearity in the force (an independent call of
:func:`break_release`)."""

import math

import numpy as np
import pytest

from breaker.control.feed import FeedGate, design_feed
from breaker.control.force_estimator import ForceEstimator, blow_notch
from breaker.control.sequence import SequenceConfig
from breaker.control.stability import break_release
from breaker.errors import InvalidParameter
from breaker.kinematics.closed_form import VERTICAL_PITCH
from breaker.model import boom_names, load_boom
from breaker.model.site import default_site

DT = 0.01


def _filtered(est: ForceEstimator, u: np.ndarray) -> np.ndarray:
    """Run the estimator's filter alone on the samples ``u`` (N), through its own update path."""
    out = np.empty_like(u)
    k_u = [0.0]
    est.instantaneous = lambda *a, **k: np.array([0.0, 0.0, k_u[0], 0.0])  # type: ignore[method-assign]
    for i, v in enumerate(u):
        k_u[0] = float(v)
        out[i] = est.update(None, np.zeros(1), np.zeros(1))[2]  # type: ignore[arg-type]
    return out


def _amplitude(y: np.ndarray, f: float) -> float:
    """Amplitude of the ``f`` (Hz) component of ``y`` over whole periods (least squares)."""
    t = np.arange(len(y)) * DT
    basis = np.column_stack([np.sin(2 * math.pi * f * t), np.cos(2 * math.pi * f * t), np.ones_like(t)])
    c, *_ = np.linalg.lstsq(basis, y, rcond=None)
    return float(math.hypot(c[0], c[1]))


@pytest.mark.parametrize("name", boom_names())
def test_low_pass_passes_the_blow_by_the_tustin_closed_form(name: str) -> None:
    """The 5 Hz first-order estimate passes ``1 / sqrt(1 + (W / w_c)^2)`` of a blow, ``W`` the
    Tustin-warped blow frequency (review A6: 64 % of a 6 Hz blow)."""
    boom = load_boom(name)
    f_b = boom.hydraulics.hammer.blow_frequency
    est = ForceEstimator(boom, DT, 5.0)
    t = np.arange(3000) * DT
    y = _filtered(est, 1e4 * np.sin(2 * math.pi * f_b * t))
    warped = 2.0 / DT * math.tan(math.pi * f_b * DT)
    expected = 1.0 / math.sqrt(1.0 + (warped / (2 * math.pi * 5.0)) ** 2)
    assert _amplitude(y[1000:], f_b) / 1e4 == pytest.approx(expected, rel=1e-3)


@pytest.mark.parametrize("name", boom_names())
def test_notch_removes_the_blow_and_keeps_the_feed(name: str) -> None:
    """With the notch the blow's sinusoid leaves the estimate (its zero sits at the blow
    frequency), a constant feed passes with gain 1."""
    boom = load_boom(name)
    f_b = boom.hydraulics.hammer.blow_frequency
    est = ForceEstimator(boom, DT, 5.0, notch_width=0.5)
    t = np.arange(3000) * DT
    y = _filtered(est, 3e4 + 1e4 * np.sin(2 * math.pi * f_b * t))
    assert _amplitude(y[1500:], f_b) < 1e-6 * 1e4
    assert float(np.mean(y[1500:])) == pytest.approx(3e4, rel=1e-6)


def test_notch_zero_and_passband() -> None:
    """The discrete notch is zero at ``e^{j w_b T}`` and matches the analog prototype at the
    prewarped frequency elsewhere."""
    b, a = blow_notch(8.0, 0.5, DT)
    z = np.exp(1j * 2 * math.pi * 8.0 * DT)
    assert abs(np.polyval(b, z) / np.polyval(a, z)) < 1e-12
    f = 2.0
    z = np.exp(1j * 2 * math.pi * f * DT)
    h = abs(np.polyval(b, z) / np.polyval(a, z))
    wa = 2 / DT * math.tan(math.pi * 8.0 * DT)
    w = 2 / DT * math.tan(math.pi * f * DT)
    analog = abs((wa**2 - w**2) / complex(wa**2 - w**2, 2 * 0.5 * wa * w))
    assert h == pytest.approx(analog, rel=1e-9)
    for bad in ({"blow_frequency": 60.0, "width": 0.5}, {"blow_frequency": 8.0, "width": 0.0}):
        with pytest.raises(InvalidParameter):
            blow_notch(dt=DT, **bad)  # type: ignore[arg-type]


def test_gate_rate_is_the_ramp_slope_through_blows() -> None:
    """Over one blow period a periodic blow adds nothing: the rate is the ramp's slope; the gate
    opens only while the ramp would not reach the reference within ``rise_s``."""
    gate = FeedGate(DT, 10.0, rise_s=0.5)
    slope = 2e4  # N/s
    for i in range(50):
        t = i * DT
        gate.update(1e4 + slope * t + 3e3 * math.sin(2 * math.pi * 10.0 * t))
    assert gate.rate == pytest.approx(slope, rel=1e-9)
    f_now = 1e4 + slope * float(np.mean(np.arange(40, 50))) * DT  # the last period's mean: the blow averages out
    assert gate.mean == pytest.approx(f_now, rel=1e-9)
    assert not gate.integrate(f_now + 0.9 * slope * 0.5)  # reached within 0.45 s by itself
    assert gate.integrate(f_now + 1.1 * slope * 0.5)  # not within 0.5 s: integrate
    assert gate.integrate(f_now - 10.0)  # above the reference and still rising: integrate down


def test_gate_refuses_bad_values_and_starts_closed() -> None:
    assert not FeedGate(DT, 8.0, 0.3).integrate(1e4)
    for bad in ((0.0, 8.0, 0.3), (DT, -1.0, 0.3), (DT, 8.0, math.nan)):
        with pytest.raises(InvalidParameter):
            FeedGate(*bad)


def _poses(name: str) -> tuple[dict[int, np.ndarray], float]:
    boom, site = load_boom(name), default_site(name)
    from breaker.control.sequence.assembly import default_ik

    ik = default_ik(boom, site, SequenceConfig())
    poses = {}
    for cell in (11, 31, 35):
        x, y = site.cell_center(cell)
        poses[cell] = ik.solve(np.array([x, y, site.rock_top_z_m]), VERTICAL_PITCH, float(site.standby_q[0]), True)
    return poses, site.feed_force_n


@pytest.mark.parametrize("name", boom_names())
def test_designed_feed_swings_the_tool_by_the_bound(name: str) -> None:
    """At the designed feed the undamped release (an independent :func:`break_release` call at
    that force) swings the tool by the bound on the limiting cell and by no more on the others;
    a bound the requested feed meets keeps it; a tiny bound gives the hammer's minimum."""
    boom = load_boom(name)
    poses, feed = _poses(name)
    swings = {c: break_release(boom, q, feed).swing_m for c, q in poses.items()}
    bound = 0.8 * max(swings.values())
    d = design_feed(boom, poses, feed, bound)
    minimum = boom.hydraulics.hammer.min_feed_force
    if 0.8 * feed >= minimum:
        assert d.feed_n == pytest.approx(0.8 * feed, rel=1e-9)
        assert d.limited_by == max(swings, key=lambda c: swings[c])
        at = {c: break_release(boom, q, d.feed_n).swing_m for c, q in poses.items()}
        assert max(at.values()) == pytest.approx(bound, rel=1e-9)
    keep = design_feed(boom, poses, feed, 1.01 * max(swings.values()))
    assert keep.feed_n == feed and keep.limited_by is None
    tiny = design_feed(boom, poses, feed, 1e-4)
    assert tiny.feed_n == minimum and tiny.below_minimum


def test_config_refuses_bad_feed_settings() -> None:
    for bad in ({"feed_integral_band": 0.0}, {"feed_integral_band": 1.5}, {"feed_integral_rise_s": -1.0},
                {"force_notch_width": 0.0}):
        with pytest.raises(InvalidParameter) as err:
            SequenceConfig(**bad)  # type: ignore[arg-type]
        assert err.value.name == next(iter(bad))
