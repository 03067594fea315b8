"""A mixed rock envelope: a share of the runs draws a convex rock, the others the flat disc, each
run's rock the same as in the all-convex or all-flat envelope (streams of their own)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from breaker.errors import InvalidParameter
from breaker.plants.sim import ConvexRock, Rock
from breaker.runs.envelope import load_spec, parse_spec, run_shape, shaped_rock

DISC = Rock(3.0, 0.5, 0.45, radius=0.3)
GRID_TOP = 0.1


def _rock(shape: str, seed: int, index: int, share: float = 0.5) -> Rock | ConvexRock:
    env = dataclasses.replace(load_spec(None), rock_shape=shape, convex_share=share)
    return shaped_rock(env, seed, index, DISC, GRID_TOP, {}, (3.0, 0.5))


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), index=st.integers(0, 10_000))
def test_a_mixed_run_draws_the_rock_of_the_convex_or_the_flat_envelope(seed: int, index: int) -> None:
    got = _rock("mixed", seed, index)
    if isinstance(got, ConvexRock):
        ref = _rock("convex", seed, index)
        assert isinstance(ref, ConvexRock) and np.array_equal(got.vertices, ref.vertices)
    else:
        assert got is DISC


def test_the_convex_share_is_the_drawn_fraction() -> None:
    # binomial: 2000 runs at share p, the fraction within 4.5 standard deviations of p
    n = 2000
    for share in (0.0, 0.3, 1.0):
        env = dataclasses.replace(load_spec(None), rock_shape="mixed", convex_share=share)
        k = sum(run_shape(env, 7, i) == "convex" for i in range(n))
        sd = math.sqrt(share * (1.0 - share) / n)
        assert abs(k / n - share) <= 4.5 * sd + 1e-12


def test_a_share_outside_zero_one_or_without_mixed_is_refused() -> None:
    for bad in (-0.1, 1.5, True, "half"):
        with pytest.raises(InvalidParameter):
            parse_spec({"rock": {"shape": "mixed", "convex_share": bad}})
    with pytest.raises(InvalidParameter):
        parse_spec({"rock": {"shape": "flat", "convex_share": 0.5}})
    assert parse_spec({"rock": {"shape": "mixed", "convex_share": 0.25}}).convex_share == 0.25
