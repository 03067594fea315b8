"""ARCHITECTURE.md's layering: a module imports only layers above it (lower numbers)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parent.parent / "breaker"

#: Layer of each top-level part of the package (ARCHITECTURE.md); 0 = shared basics.
LAYERS = {
    "errors": 0,
    "signals": 0,
    "model": 1,
    "kinematics": 2,
    "control": 3,
    "perception": 3,
    "plants": 4,
    "identification": 4,
    "runs": 5,
    "cli": 5,
    "viz": 5,
    "web": 5,
}


def _part(module: str) -> str:
    return module.split(".")[1] if module.count(".") >= 1 else ""


def _modules() -> list[Path]:
    return sorted(p for p in PACKAGE.rglob("*.py") if p.parent != PACKAGE or p.name != "__init__.py")


def _imports(path: Path) -> list[tuple[int, str]]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    out = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out += [(node.lineno, a.name) for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            out.append((node.lineno, node.module))
    return [(line, name) for line, name in out if name == "breaker" or name.startswith("breaker.")]


def test_every_part_has_a_layer() -> None:
    parts = {p.relative_to(PACKAGE).parts[0].removesuffix(".py") for p in _modules()}
    unknown = parts - set(LAYERS) - {"__init__", "py.typed"}
    assert not unknown, f"add these to LAYERS (and ARCHITECTURE.md): {sorted(unknown)}"


@pytest.mark.parametrize("path", _modules(), ids=lambda p: str(p.relative_to(PACKAGE)))
def test_module_imports_only_layers_above(path: Path) -> None:
    own = LAYERS[path.relative_to(PACKAGE).parts[0].removesuffix(".py")]
    bad = []
    for line, name in _imports(path):
        part = _part(name)
        if name == "breaker":
            part = "model"  # the top-level package re-exports the model layer
        layer = LAYERS.get(part)
        if layer is not None and layer > own:
            bad.append(f"line {line}: imports {name} (layer {layer}) from layer {own}")
    assert not bad, "; ".join(bad)
