"""The approach's slow-down band covers the rock-height uncertainty: a rock as tall as the campaign
envelope allows is met at the site's approach speed, not on the fast part of the descent."""

from __future__ import annotations

import pytest

from breaker.control.sequence import SequenceConfig
from breaker.errors import InvalidParameter
from breaker.model import load_boom
from breaker.model.site import default_site
from breaker.runs.report import build_report
from breaker.runs.scenario import default_rock, run_target


def test_tallest_expected_rock_is_met_at_the_approach_speed():
    boom, site = load_boom("x88_540r"), default_site("x88_540r")
    cfg = SequenceConfig()
    rock = default_rock(site, 35, top_z=site.rock_top_z_m + cfg.rock_height_uncertainty_m - 0.01)
    report = build_report(run_target(boom, site, 35, seed=35, rock=rock, config=cfg))
    assert report["completed"], report
    # the descent's speed at first contact: within the approach speed (plus encoder noise)
    assert report["impact_speed_m_s"] <= 1.1 * site.approach_speed_m_s


def test_uncertainty_is_validated():
    with pytest.raises(InvalidParameter, match="rock_height_uncertainty_m"):
        SequenceConfig(rock_height_uncertainty_m=-0.1)
