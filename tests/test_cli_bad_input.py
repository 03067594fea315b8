"""Bad command-line input: one error line on stderr, a non-zero exit, never a traceback.

The cases of issue 15 (each ended in a traceback or an unclear message), run in-process through
``breaker.cli.main`` (an exception escaping it would fail the test with its traceback). Also: a
truncated CAN log replays what it holds with a warning, and a failed ``identify`` leaves no
partial output.
"""

from __future__ import annotations

import logging
from pathlib import Path

import numpy as np
import pytest
from can_support import HoldController, ScriptedPlant, channel

import breaker
from breaker.cli import main
from breaker.plants import run_loop
from breaker.plants.can import CanConfig, CanPlant, LogReplayPlant, VirtualBoomNode

URDF = str(Path(breaker.urdf_path("x88_540r")))


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> Path:
    d = tmp_path_factory.mktemp("bad")
    (d / "empty.blf").write_bytes(b"")
    (d / "corrupt.blf").write_bytes(np.random.default_rng(0).bytes(3000))
    (d / "header.blf").write_bytes(b"LOGG")
    (d / "binary.urdf").write_bytes(b"\x89PNG\r\n\x1a\n" + np.random.default_rng(1).bytes(500))
    (d / "binary.toml").write_bytes(b"\xff\xfe\x00" * 50)
    np.savez(d / "empty.npz")
    return d


CASES = {
    "run --max-time 0": (["run", "--target", "23", "--max-time", "0"], 2, "--max-time"),
    "run --max-time -1": (["run", "--target", "23", "--max-time", "-1"], 2, "--max-time"),
    "run --max-time nan": (["run", "--target", "23", "--max-time", "nan"], 2, "finite"),
    "run --target nan": (["run", "--target", "nan"], 2, "--target"),
    "serve --port 99999": (["serve", "--port", "99999", "--no-view"], 2, "65535"),
    "serve --port -1": (["serve", "--port", "-1", "--no-view"], 2, "65535"),
    "serve --speed nan": (["serve", "--speed", "nan", "--no-view"], 2, "finite"),
    "serve --heartbeat-timeout 0": (["serve", "--heartbeat-timeout", "0", "--no-view"], 2, "> 0"),
    "info --q nan": (["info", URDF, "--q", "nan", "nan", "nan", "nan"], 2, "finite"),
    "view --q inf": (["view", "--q", "inf", "0", "0", "0"], 2, "finite"),
    "view --replay empty": (["view", "--replay", "{d}/empty.blf"], 1, "empty.blf"),
    "view --replay corrupt": (["view", "--replay", "{d}/corrupt.blf"], 1, "corrupt.blf"),
    "view --replay header only": (["view", "--replay", "{d}/header.blf"], 1, "header.blf"),
    "identify empty blf": (["identify", "{d}/empty.blf", "--boom", "x88_540r", "--out", "{d}/out"], 1, "empty.blf"),
    "identify corrupt blf": (["identify", "{d}/corrupt.blf", "--boom", "x88_540r", "--out", "{d}/out"], 1,
                             "corrupt.blf"),
    "identify empty npz": (["identify", "{d}/empty.npz", "--out", "{d}/out"], 1, "empty.npz"),
    "identify --cutoff nan": (["identify", "{d}/empty.npz", "--cutoff", "nan"], 2, "finite"),
    "check binary urdf": (["check", "{d}/binary.urdf"], 1, "binary.urdf"),
    "info binary urdf": (["info", "{d}/binary.urdf"], 1, "binary.urdf"),
    "workspace binary site": (["workspace", "--site", "{d}/binary.toml"], 1, "binary.toml"),
    "workspace --resolution 0": (["workspace", "--resolution", "0"], 2, "> 0"),
    "can-load --limit nan": (["can-load", "--limit", "nan"], 2, "finite"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_input_is_one_line_and_a_nonzero_exit(
    case: str, files: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv, want_rc, needle = CASES[case]
    argv = [a.format(d=files) for a in argv]
    try:
        rc = main(argv)
    except SystemExit as stop:  # argparse's own exit for a bad argument
        rc = int(stop.code or 0)
    err = capsys.readouterr().err
    assert rc == want_rc, (rc, err)
    assert err.count("\n") == 1 and err.startswith("breaker "), err
    assert needle in err and "Traceback" not in err, err
    assert not (files / "out").exists(), "a failed identify left output"


def _blf(path: Path, cycles: int) -> None:
    boom = breaker.load_boom("mc_compact")
    cfg = CanConfig(channel=channel(), realtime=False, log_path=str(path))
    goal = boom.q_lower + 0.3 * (boom.q_upper - boom.q_lower)
    with VirtualBoomNode(ScriptedPlant(boom), config=cfg), CanPlant(boom, cfg) as plant:
        run_loop(plant, HoldController(goal), cycles)


def test_a_truncated_log_replays_what_it_holds_with_a_warning(
    tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    whole, cut = tmp_path / "whole.blf", tmp_path / "cut.blf"
    _blf(whole, 3000)
    data = whole.read_bytes()
    cut.write_bytes(data[: int(0.6 * len(data))])
    boom = breaker.load_boom("mc_compact")
    with LogReplayPlant(boom, whole) as full:
        n_full = len(full.frames)
    with caplog.at_level(logging.WARNING), LogReplayPlant(boom, cut) as part:
        n_cut = len(part.frames)
    assert 0 < n_cut < n_full
    assert any("cut.blf" in r.getMessage() and "truncated" in r.getMessage() for r in caplog.records), caplog.text


def test_a_failed_identify_leaves_no_partial_output(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                    capsys: pytest.CaptureFixture[str]) -> None:
    import breaker.identification.urdf_io as urdf_io

    def friction_fails(*args: object, **kw: object) -> str:
        raise breaker.errors.BreakerError("friction could not be written")

    monkeypatch.setattr(urdf_io, "friction_toml", friction_fails)
    out = tmp_path / "out"
    log = tmp_path / "run.npz"
    rc = main(["identify", str(log), "--boom", "mc_compact", "--simulate", "--periods", "2", "--out", str(out)])
    assert rc == 1 and "friction could not be written" in capsys.readouterr().err
    assert not out.exists() or not any(out.iterdir())
    assert not [p for p in tmp_path.iterdir() if "partial" in p.name]
