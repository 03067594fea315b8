"""Contact detection with hysteresis."""

import pytest

from breaker.control.contact_detector import ContactDetector
from breaker.errors import InvalidParameter


def test_hysteresis_and_debounce():
    d = ContactDetector(5000.0, 2000.0, on_samples=2, off_samples=3)
    seq = [0, 6000, 0, 6000, 6000, 3000, 1000, 1000, 4000, 1000, 1000, 1000]
    out = [d.update(f) for f in seq]
    assert out == [False, False, False, False, True, True, True, True, True, True, True, False]


def test_thresholds_checked():
    with pytest.raises(InvalidParameter, match="off_threshold"):
        ContactDetector(1000.0, 2000.0)
