"""The public top level and the subpackages' curated exports: every name imports, ``__all__`` is
exact, and ``import breaker`` leaves the heavy layers unimported until they are used."""

from __future__ import annotations

import importlib
import subprocess
import sys
import types

import pytest

import breaker

TOP = {
    "Boom",
    "BreakerError",
    "BreakingSequence",
    "CanPlant",
    "ClosedFormIK",
    "Command",
    "QpIK",
    "SensorSample",
    "Simulator",
    "Site",
    "default_site",
    "errors",
    "load_boom",
    "load_site",
    "run_loop",
    "urdf_path",
}

#: Where each top-level name is defined (an independent list, not read from breaker/__init__).
ORIGIN = {
    "Boom": "breaker.model.boom",
    "BreakerError": "breaker.errors",
    "BreakingSequence": "breaker.control",
    "CanPlant": "breaker.plants.can.driver",
    "ClosedFormIK": "breaker.kinematics.closed_form",
    "Command": "breaker.signals",
    "QpIK": "breaker.kinematics.qp_ik",
    "SensorSample": "breaker.signals",
    "Simulator": "breaker.plants.sim",
    "Site": "breaker.model.site",
    "default_site": "breaker.model.site",
    "load_boom": "breaker.model.resources",
    "load_site": "breaker.model.site",
    "run_loop": "breaker.plants.loop",
    "urdf_path": "breaker.model.resources",
}

SUBPACKAGES = (
    "breaker.model",
    "breaker.kinematics",
    "breaker.plants",
    "breaker.plants.can",
    "breaker.runs",
    "breaker.identification",
    "breaker.viz",
    "breaker.web",
)


def test_top_level_all_is_exact() -> None:
    assert set(breaker.__all__) == TOP
    assert len(breaker.__all__) == len(TOP)
    assert set(dir(breaker)) >= TOP


@pytest.mark.parametrize("name", sorted(ORIGIN))
def test_top_level_name_is_the_defined_object(name: str) -> None:
    module = importlib.import_module(ORIGIN[name])
    assert getattr(breaker, name) is getattr(module, name)


def test_errors_module_is_exported() -> None:
    assert breaker.errors is importlib.import_module("breaker.errors")


def test_unknown_attribute_is_an_attribute_error() -> None:
    with pytest.raises(AttributeError, match="no_such_name"):
        breaker.no_such_name  # noqa: B018


@pytest.mark.parametrize("package", SUBPACKAGES)
def test_subpackage_all_names_exist_and_are_exported(package: str) -> None:
    module = importlib.import_module(package)
    assert len(set(module.__all__)) == len(module.__all__)
    for name in module.__all__:
        assert hasattr(module, name), f"{package}.__all__ lists {name!r}, which is missing"
    public = {n for n, v in vars(module).items() if not n.startswith("_") and not _is_submodule(v)}
    public -= {"annotations"}
    assert public == set(module.__all__), f"{package}: exported but not in __all__ or vice versa"


@pytest.mark.parametrize("package", SUBPACKAGES)
def test_subpackages_export_no_error_classes(package: str) -> None:
    """Errors live in breaker.errors only."""
    module = importlib.import_module(package)
    errs = [n for n in module.__all__ if isinstance(getattr(module, n), type) and issubclass(getattr(module, n), Exception)]
    assert errs == []


def _is_submodule(value: object) -> bool:
    return isinstance(value, types.ModuleType)


def test_import_breaker_leaves_the_heavy_layers_for_later() -> None:
    code = (
        "import sys, breaker\n"
        "heavy = ['breaker.kinematics', 'breaker.control', 'breaker.plants', 'qpsolvers', 'daqp', 'can']\n"
        "print(','.join(m for m in heavy if m in sys.modules))\n"
        "breaker.QpIK\n"
        "print('breaker.kinematics' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout.split("\n")
    assert out[0] == ""
    assert out[1] == "True"
