"""The shipped booms and sites travel inside the wheel, so load_boom works installed too."""

from __future__ import annotations

import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def wheel(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("wheel")
    subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--quiet", "--no-deps", "--no-build-isolation", "-w", str(out), str(ROOT)],
        check=True,
        capture_output=True,
    )
    return next(out.glob("breaker-*.whl"))


def test_wheel_contains_the_urdfs_and_the_typed_marker(wheel: Path) -> None:
    names = set(zipfile.ZipFile(wheel).namelist())
    for urdf in (ROOT / "urdf").glob("*.urdf"):
        assert f"breaker/urdf/{urdf.name}" in names
    assert "breaker/py.typed" in names


def test_installed_layout_loads_the_reference_boom(wheel: Path, tmp_path: Path) -> None:
    """Unpacked wheel on sys.path, outside the source tree: load_boom finds its URDF."""
    zipfile.ZipFile(wheel).extractall(tmp_path)
    code = (
        "import breaker, pathlib; b = breaker.load_boom(); "
        "p = pathlib.Path(b.description.path).resolve(); "
        f"assert str(p).startswith({str(tmp_path.resolve())!r}), p; print(b.nq)"
    )
    proc = subprocess.run(
        [sys.executable, "-I", "-c", f"import sys; sys.path.insert(0, {str(tmp_path)!r}); {code}"],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        check=False,
    )
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "4"
