"""Malformed boom files of the kinds a boom maker writes: ``breaker check`` and ``breaker run``
refuse each in one line naming the element and what is allowed, exit 1, no traceback.

Each case is a transformation of a shipped boom's files written by regular expressions that do
not know the boom (the first actuator, the first moving link, the last joint's encoder, ...), so
``check`` is run on every shipped boom; ``run`` (which audits the boom as ``check`` does before
it simulates) on one.
"""

from __future__ import annotations

import re
import shutil
from collections.abc import Callable
from pathlib import Path

import pytest

from breaker.cli import main
from breaker.model import Boom, boom_names, urdf_path
from breaker.model.site import sites_dir

Files = tuple[str, str, str]  # URDF text, DBC text, site text


def _first_actuator(urdf: str) -> re.Match[str]:
    m = re.search(r'<breaker:actuator name="(\w+)" kind="\w+" joint="(\w+)"', urdf)
    assert m is not None
    return m


def no_hydraulics(f: Files) -> tuple[Files, list[str]]:
    urdf, n = re.subn(r"<breaker:hydraulics[^>]*/>", "", f[0])
    assert n == 1
    return (urdf, f[1], f[2]), ["breaker:hydraulics", "exactly one"]


def unknown_joint(f: Files) -> tuple[Files, list[str]]:
    m = _first_actuator(f[0])
    urdf = f[0][: m.start(2)] + m.group(2) + "_typo" + f[0][m.end(2) :]
    return (urdf, f[1], f[2]), [f"actuator '{m.group(1)}'", f"{m.group(2)}_typo", "moving joint"]


def inverted_stroke(f: Files) -> tuple[Files, list[str]]:
    m = re.search(r'<breaker:stroke min="([^"]+)" max="([^"]+)"/>', f[0])
    assert m is not None
    urdf = f[0][: m.start()] + f'<breaker:stroke min="{m.group(2)}" max="{m.group(1)}"/>' + f[0][m.end() :]
    name = re.findall(r'<breaker:actuator name="(\w+)"', f[0][: m.start()])[-1]  # the one holding it
    return (urdf, f[1], f[2]), [f"actuator '{name}'", "0 < min < max"]


def _moving_link_mass(f: Files, value: str) -> tuple[str, str]:
    """The first moving link's mass set to ``value``; (URDF, link name)."""
    child = re.search(r'<joint name="\w+" type="(?:revolute|prismatic)">\s*<parent link="\w+"/>\s*<child link="(\w+)"/>', f[0])
    assert child is not None
    link = child.group(1)
    m = re.search(rf'<link name="{link}">.*?<mass value="([^"]+)"/>', f[0], re.S)
    assert m is not None
    return f[0][: m.start(1)] + value + f[0][m.end(1) :], link


def nan_mass(f: Files) -> tuple[Files, list[str]]:
    urdf, link = _moving_link_mass(f, "nan")
    return (urdf, f[1], f[2]), [f"link '{link}'", "finite"]


def negative_mass(f: Files) -> tuple[Files, list[str]]:
    urdf, link = _moving_link_mass(f, "-350")
    return (urdf, f[1], f[2]), [f"link '{link}'", "mass must be positive"]


def millimetres(f: Files) -> tuple[Files, list[str]]:
    def milli(m: re.Match[str]) -> str:
        return f'{m.group(1)}="{" ".join(str(1000.0 * float(x)) for x in m.group(2).split())}"'

    urdf = re.sub(r'\b(xyz|diameter|min|max|length|rocker_pivot|coupler_pin|rocker_length|coupler_length)="([^"]+)"', milli, f[0])
    return (urdf, f[1], f[2]), ["millimetres", "metres"]


def narrow_encoder(f: Files) -> tuple[Files, list[str]]:
    """The last joint's encoder signal: a scale that spans only 1.7 cm (mrad) of physical range."""
    boom = Boom.from_xml(f[0])
    joint = boom.joint_names[-1]
    role = re.search(rf'BA_ "BreakerRole" SG_ (\d+) (\w+) "q:{joint}";', f[1])
    assert role is not None
    frame, signal = role.groups()
    block = re.search(rf"^BO_ {frame} (\w+):.*?^ SG_ {signal} : [^(]*\(([^,]+),([^)]+)\) \[([^|]+)\|([^\]]+)\]", f[1], re.S | re.M)
    assert block is not None
    lo = float(block.group(3))
    dbc = f[1][: block.start(2)] + f"1e-09,{lo!r}) [{lo!r}|{lo + 0.0167:.6f}" + f[1][block.end(5) :]
    return (f[0], dbc, f[2]), [f"'{block.group(1)}'", f"joint '{joint}'", "widen the signal"]


def missing_dbc(f: Files) -> tuple[Files, list[str]]:
    urdf, n = re.subn(r'<breaker:can dbc="[^"]+"/>', '<breaker:can dbc="nowhere.dbc"/>', f[0])
    assert n == 1
    return (urdf, f[1], f[2]), ["DBC file", "nowhere.dbc", "no such file"]


def grid_out_of_reach(f: Files) -> tuple[Files, list[str]]:
    site, n = re.subn(r"center_m = \[[^\]]*\]", "center_m = [60.0, 0.0]", f[2])
    assert n == 1
    return (f[0], f[1], site), ["grid.center_m", "no cell", "within reach"]


def grid_in_millimetres(f: Files) -> tuple[Files, list[str]]:
    def milli(m: re.Match[str]) -> str:
        return f"{m.group(1)} = [{', '.join(str(1000.0 * float(x)) for x in m.group(2).split(','))}]"

    site = re.sub(r"(center_m) = \[([^\]]*)\]", milli, f[2], count=1)
    return (f[0], f[1], site), ["grid.center_m", "millimetres"]


CASES: dict[str, Callable[[Files], tuple[Files, list[str]]]] = {
    fn.__name__: fn
    for fn in (
        no_hydraulics, unknown_joint, inverted_stroke, nan_mass, negative_mass, millimetres,
        narrow_encoder, missing_dbc, grid_out_of_reach, grid_in_millimetres,
    )
}  # fmt: skip


def _files(name: str) -> tuple[Files, str]:
    urdf = urdf_path(name).read_text()
    dbc_name = re.search(r'<breaker:can dbc="([^"]+)"', urdf)
    assert dbc_name is not None
    dbc = (urdf_path(name).parent / dbc_name.group(1)).read_text()
    return (urdf, dbc, (sites_dir() / f"{name}.toml").read_text()), dbc_name.group(1)


def _write(tmp_path: Path, name: str, case: str) -> tuple[Path, Path, list[str]]:
    files, dbc_name = _files(name)
    (urdf, dbc, site), needles = CASES[case](files)
    (tmp_path / dbc_name).write_text(dbc)
    (tmp_path / f"{name}.urdf").write_text(urdf)
    (tmp_path / f"{name}.toml").write_text(site)
    return tmp_path / f"{name}.urdf", tmp_path / f"{name}.toml", needles


def _refused(capsys: pytest.CaptureFixture[str], argv: list[str], needles: list[str]) -> None:
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"breaker {argv[0]}: error:"), err
    assert "Traceback" not in err
    for needle in needles:
        assert needle in err, (needle, err)


@pytest.mark.parametrize("name", boom_names())
@pytest.mark.parametrize("case", sorted(CASES))
def test_check_refuses_a_malformed_boom_in_one_line(
    case: str, name: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    urdf, site, needles = _write(tmp_path, name, case)
    _refused(capsys, ["check", str(urdf), "--site", str(site)], needles)


@pytest.mark.parametrize("case", sorted(CASES))
def test_run_refuses_a_malformed_boom_in_one_line(
    case: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    urdf, site, needles = _write(tmp_path, "mc_compact", case)
    argv = ["run", "--target", "23", "--quiet", "--max-time", "0.05", "--boom", str(urdf), "--site", str(site)]
    _refused(capsys, argv, needles)


def test_the_unchanged_files_pass(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The transformations are the culprits: the same files written untouched pass."""
    files, dbc_name = _files("mc_compact")
    (tmp_path / dbc_name).write_text(files[1])
    (tmp_path / "b.urdf").write_text(files[0])
    (tmp_path / "b.toml").write_text(files[2])
    assert main(["check", str(tmp_path / "b.urdf"), "--site", str(tmp_path / "b.toml")]) == 0
    assert capsys.readouterr().out.startswith("OK")
    shutil.rmtree(tmp_path)
