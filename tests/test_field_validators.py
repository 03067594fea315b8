"""The shared field checks of the settings dataclasses (``breaker.errors.require_*``)."""

from __future__ import annotations

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from breaker.control.sequence.config import SequenceConfig
from breaker.errors import (
    BreakerError,
    IdentificationError,
    InvalidParameter,
    require_count,
    require_flag,
    require_number,
)
from breaker.identification.processing import FilterSettings


@given(st.floats(allow_nan=False, allow_infinity=False))
def test_a_finite_number_in_range_is_returned_as_float(v: float) -> None:
    assert require_number("x", v, lambda u: u >= 0.0 or u < 0.0, "any") == v


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf, True, False, "1.0", None, [1.0]])
def test_non_numbers_and_non_finite_values_are_refused_by_name(bad: object) -> None:
    with pytest.raises(InvalidParameter) as err:
        require_number("settle_s", bad, lambda v: v > 0.0, "finite and positive (s)")
    assert err.value.name == "settle_s"
    assert "settle_s" in str(err.value) and "finite and positive (s)" in str(err.value)


@given(st.floats(allow_nan=False, allow_infinity=False))
def test_the_range_decides_for_finite_values(v: float) -> None:
    if v > 0.0:
        assert require_number("x", v, lambda u: u > 0.0, "positive") == v
    else:
        with pytest.raises(InvalidParameter):
            require_number("x", v, lambda u: u > 0.0, "positive")


@given(st.integers(-5, 5), st.integers(0, 2))
def test_counts(v: int, minimum: int) -> None:
    if v >= minimum:
        assert require_count("n", v, minimum) == v
    else:
        with pytest.raises(InvalidParameter, match=f"an integer >= {minimum}"):
            require_count("n", v, minimum)


@pytest.mark.parametrize("bad", [True, 1.0, "2", None])
def test_a_count_is_an_int_not_a_bool_or_float(bad: object) -> None:
    with pytest.raises(InvalidParameter):
        require_count("n", bad)


@pytest.mark.parametrize("bad", [1, 0, "yes", None])
def test_a_flag_is_a_bool(bad: object) -> None:
    with pytest.raises(InvalidParameter, match="a bool"):
        require_flag("decimate", bad)
    assert require_flag("decimate", True) is True


def test_a_layer_keeps_its_own_error() -> None:
    def refuse(name: str, value: object, allowed: str) -> BreakerError:
        return IdentificationError(f"option '{name}'", f"must be {allowed}, got {value!r}")

    with pytest.raises(IdentificationError, match="option 'cutoff_hz': must be positive"):
        require_number("cutoff_hz", -1.0, lambda v: v > 0.0, "positive", refuse)


@pytest.mark.parametrize(
    ("field", "bad"),
    [("cutoff_hz", 0.0), ("cutoff_hz", math.nan), ("order", 0), ("order", 11), ("order", 2.0), ("trim_s", -0.1),
     ("gap_factor", 1.0), ("guard_periods", -1.0), ("guard_periods", math.inf), ("min_pressure_pa", -1.0),
     ("decimate", 1)],
)
def test_identification_filter_settings_name_the_option(field: str, bad: object) -> None:
    with pytest.raises(IdentificationError, match=f"option '{field}'"):
        FilterSettings(**{field: bad})  # type: ignore[arg-type]


@pytest.mark.parametrize(
    ("field", "bad"),
    [("settle_s", -1.0), ("settle_s", math.nan), ("slip_retries", -1), ("slip_retries", True),
     ("max_air_contacts", 1.5), ("path_check_samples", 0), ("air_threshold_growth", 0.5)],
)
def test_sequence_config_names_the_field(field: str, bad: object) -> None:
    with pytest.raises(InvalidParameter) as err:
        SequenceConfig(**{field: bad})  # type: ignore[arg-type]
    assert err.value.name == field
