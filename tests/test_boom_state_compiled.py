"""Boom.state's compiled update against its general path and against independent references
(eye-frame strokes, finite differences of the strokes and of the pitch)."""

from __future__ import annotations

import numpy as np
import pytest

import breaker
from breaker.model import Boom, boom_names

BOOMS = list(boom_names())


def general_state(b: Boom, q: np.ndarray):  # type: ignore[no-untyped-def]
    """``b.state(q)`` on the general path (no compiled kernel)."""
    laws, b._state_laws = b._state_laws, None
    try:
        return b.state(q)
    finally:
        b._state_laws = laws


@pytest.mark.parametrize("name", BOOMS)
def test_compiled_state_equals_general_and_references(name: str) -> None:
    b = breaker.load_boom(name)
    rng = np.random.default_rng(11)
    for _ in range(20):
        q = b.q_lower + rng.uniform(0, 1, b.nq) * (b.q_upper - b.q_lower)
        s, g = b.state(q), general_state(b, q)
        for field in s._fields:
            np.testing.assert_allclose(getattr(s, field), getattr(g, field), rtol=1e-14, atol=1e-14)
        np.testing.assert_allclose(s.strokes, b.strokes(q), rtol=0, atol=1e-12)
        for j in range(b.nq):
            e = np.zeros(b.nq)
            e[j] = 1e-6
            lo, hi = b.state(q - e), b.state(q + e)
            np.testing.assert_allclose(s.J_c[:, j], (b.strokes(q + e) - b.strokes(q - e)) / 2e-6, atol=1e-7)
            assert s.J_task[3, j] == pytest.approx((hi.pitch - lo.pitch) / 2e-6, abs=1e-6)
        # fresh arrays every call: the caller may keep them
        s2 = b.state(q)
        assert not np.shares_memory(s.J_task, s2.J_task) and not np.shares_memory(s.q, q)


@pytest.mark.parametrize("name", BOOMS)
def test_every_shipped_boom_takes_the_compiled_path(name: str) -> None:
    b = breaker.load_boom(name)
    assert b._state_laws is not None and b._state_args is not None


def test_a_linkage_that_cannot_close_raises_on_the_compiled_path() -> None:
    """The compiled update hands a four-bar beyond its closing range to the general path, which
    raises (the sweep also covers angles where it closes, where both paths agree)."""
    from breaker.errors import InvalidParameter

    b = breaker.load_boom("ql_twin")
    joint = b._linked[0][1]
    raised = 0
    for angle in np.linspace(-6.0, 6.0, 49):
        q = b.neutral()
        q[joint] = angle
        try:
            g = general_state(b, q)
        except InvalidParameter:
            with pytest.raises(InvalidParameter):
                b.state(q)
            raised += 1
        else:
            np.testing.assert_array_equal(b.state(q).strokes, g.strokes)
    assert 0 < raised < 49
