"""The error hierarchy: one base, data-carrying subclasses, nothing bare from the public API."""

from __future__ import annotations

import inspect
from pathlib import Path

import can
import numpy as np
import pytest

import breaker
from breaker import errors
from breaker.errors import (
    BreakerError,
    DescriptionError,
    InvalidParameter,
    MalformedFrame,
    ModelError,
    PlantError,
    SiteError,
    TaskError,
)
from breaker.kinematics import Configuration
from breaker.plants.can import FaultyBus
from breaker.plants.plant import Plant


def test_every_error_is_a_breaker_error() -> None:
    classes = [c for _, c in inspect.getmembers(errors, inspect.isclass) if issubclass(c, Exception)]
    assert len(classes) >= 20
    assert all(issubclass(c, BreakerError) for c in classes), classes
    assert issubclass(MalformedFrame, PlantError)
    assert issubclass(TaskError, InvalidParameter) and issubclass(InvalidParameter, ValueError)


def test_no_error_class_outside_errors_module() -> None:
    root = Path(errors.__file__).parent
    offenders = []
    for path in root.rglob("*.py"):
        if path == Path(errors.__file__):
            continue
        for line in path.read_text(encoding="utf-8").splitlines():
            if line.startswith("class ") and ("Error" in line.split("(")[0] or "Exception)" in line):
                offenders.append(f"{path.name}: {line}")
    assert not offenders


@pytest.mark.parametrize("cls", [ModelError, SiteError])
def test_description_errors_carry_element_value_reason(cls: type[DescriptionError]) -> None:
    err = cls("grid.rows", -1, "must be positive", "site.toml")
    assert (err.element, err.value, err.reason, err.path) == ("grid.rows", -1, "must be positive", "site.toml")
    assert "site.toml" in str(err) and "-1" in str(err) and "must be positive" in str(err)


def test_site_error_names_its_key() -> None:
    assert SiteError("grid.rows", 0, "must be >= 1").key == "grid.rows"


def test_task_error_carries_name_value_allowed() -> None:
    err = TaskError("gain", 2.0, "a number in (0, 1]")
    assert (err.name, err.value, err.allowed) == ("gain", 2.0, "a number in (0, 1]")
    assert "gain" in str(err) and "2.0" in str(err)


def test_wrong_q_shape_names_the_parameter(reference_boom: breaker.Boom) -> None:
    q = np.zeros(reference_boom.nq + 1)
    for call in (reference_boom.tool_position, lambda q: Configuration(reference_boom, q)):
        with pytest.raises(InvalidParameter) as info:
            call(q)
        assert info.value.name == "q" and info.value.value == q.shape
        assert f"({reference_boom.nq},)" in info.value.allowed


def test_fault_injection_settings_are_checked() -> None:
    with can.Bus(interface="virtual", channel="test_errors") as inner:
        with pytest.raises(InvalidParameter, match="drop_rate") as info:
            FaultyBus(inner, drop_rate=1.5)
        assert info.value.value == 1.5
        with pytest.raises(InvalidParameter, match="delay_s"):
            FaultyBus(inner, delay_s=-1.0)


def test_plant_control_period_is_checked(reference_boom: breaker.Boom) -> None:
    class _Plant(Plant):
        def _read(self):  # type: ignore[no-untyped-def]
            raise NotImplementedError

        def _write(self, command):  # type: ignore[no-untyped-def]
            raise NotImplementedError

        def _advance(self):  # type: ignore[no-untyped-def]
            raise NotImplementedError

    with pytest.raises(InvalidParameter) as info:
        _Plant(reference_boom, control_period=0.0)
    assert info.value.name == "control_period" and info.value.value == 0.0
