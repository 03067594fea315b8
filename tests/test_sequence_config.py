"""SequenceConfig: a bad setting is refused with the field's name; the settings reach the parts."""

from __future__ import annotations

import math

import pytest

from breaker.control import BreakingSequence, SequenceConfig
from breaker.errors import InvalidParameter
from breaker.model import load_boom
from breaker.model.site import default_site

BAD = [
    ("dt", 0.0),
    ("dt", math.nan),
    ("impedance_stiffness", -1.0),
    ("environment_stiffness", 0.0),
    ("force_cutoff_hz", math.inf),
    ("contact_on_fraction", 1.0),
    ("contact_release_ratio", 0.0),
    ("contact_off_fraction", 1.5),
    ("feed_established_fraction", -0.1),
    ("contact_on_samples", 0),
    ("contact_off_samples", 2.5),
    ("path_check_samples", True),
    ("plan_check_samples", 0),
    ("precontact_margin_m", -0.01),
    ("precontact_band_m", math.nan),
    ("ik_floor_offset_m", -0.01),
    ("pose_tolerance_rad", 0.0),
    ("joint_limit_margin_rad", -1e-6),
    ("joint_speed_fraction", 0.0),
    ("joint_speed_fraction", 1.01),
    ("travel_time_s", -15.0),
    ("settle_s", 0.0),
    ("max_tracking_error_m", -0.5),
]


@pytest.mark.parametrize(("name", "value"), BAD)
def test_a_bad_setting_names_its_field(name: str, value: object) -> None:
    with pytest.raises(InvalidParameter) as info:
        SequenceConfig(**{name: value})  # type: ignore[arg-type]
    assert info.value.name == name
    assert name in str(info.value)


def test_the_defaults_and_the_edges_are_accepted() -> None:
    SequenceConfig()
    SequenceConfig(joint_speed_fraction=1.0, travel_time_s=None, precontact_margin_m=0.0, contact_on_samples=1)


def test_the_settings_reach_the_contact_detector() -> None:
    boom, site = load_boom("x88_540r"), default_site("x88_540r")
    cfg = SequenceConfig(contact_on_fraction=0.2, contact_release_ratio=0.25, contact_on_samples=4, contact_off_samples=5)
    det = BreakingSequence(boom, site, config=cfg, record=False).detector
    on = 0.2 * site.feed_force_n
    assert det.on_threshold == pytest.approx(on)
    assert det.off_threshold == pytest.approx(0.25 * on)
    assert (det.on_samples, det.off_samples) == (4, 5)
