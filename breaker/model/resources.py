"""The URDFs shipped with the package: found installed (wheel) or in a source checkout."""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from breaker.errors import UnknownName

if TYPE_CHECKING:
    from breaker.model.boom import Boom

#: The reference boom of the thesis.
DEFAULT_BOOM = "x88_540r"


def urdf_dir() -> Path:
    """The folder holding the shipped URDFs."""
    here = Path(__file__).resolve().parent.parent
    installed = here / "urdf"
    if installed.is_dir():
        return installed
    return here.parent / "urdf"


def boom_names() -> tuple[str, ...]:
    """Names of the shipped booms (URDF file stems)."""
    return tuple(sorted(p.stem for p in urdf_dir().glob("*.urdf")))


def urdf_path(name: str = DEFAULT_BOOM) -> Path:
    """Path of a shipped boom's URDF.

    Raises:
        UnknownName: No shipped boom has this name.
    """
    path = urdf_dir() / f"{name}.urdf"
    if not path.is_file():
        raise UnknownName("boom", name, boom_names())
    return path


def load_boom(name_or_path: str | Path = DEFAULT_BOOM) -> Boom:
    """Load a shipped boom by name, or any boom by URDF path.

    Raises:
        UnknownName: ``name_or_path`` is neither a shipped boom nor an existing ``.urdf`` path.
        ModelError: The URDF is invalid.
    """
    from breaker.model.boom import Boom

    text = str(name_or_path)
    if text.endswith(".urdf") or "/" in text:
        return Boom.from_urdf(text)
    return Boom.from_urdf(urdf_path(text))
