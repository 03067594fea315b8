"""A recorded run replays offline: the same samples, the same commands, the same fault."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from can_support import HoldController, ScriptedPlant, channel, no_open_buses  # noqa: F401

import breaker
from breaker.errors import PlantError
from breaker.plants import run_loop
from breaker.plants.can import CanConfig, CanPlant, LogReplayPlant, VirtualBoomNode


def _goal(boom: breaker.Boom) -> np.ndarray:
    return boom.q_lower + 0.3 * (boom.q_upper - boom.q_lower)


@pytest.mark.parametrize("suffix", [".blf", ".asc", ".log"])
def test_replay_reproduces_samples_and_commands(tmp_path: Path, suffix: str) -> None:
    boom = breaker.load_boom("mc_compact")
    path = tmp_path / f"run{suffix}"
    cfg = CanConfig(channel=channel(), realtime=False, log_path=str(path))
    n = 120
    with VirtualBoomNode(ScriptedPlant(boom), config=cfg), CanPlant(boom, cfg) as plant:
        live = run_loop(plant, HoldController(_goal(boom)), n)
    with LogReplayPlant(boom, path) as replay:
        again = run_loop(replay, HoldController(_goal(boom)), n)
        recorded = replay.recorded
    assert len(again.samples) == n
    for a, b in zip(live.samples, again.samples, strict=True):
        assert a.time == b.time
        np.testing.assert_array_equal(a.q, b.q)
        np.testing.assert_array_equal(a.p1, b.p1)
        np.testing.assert_array_equal(a.p2, b.p2)
        assert a.fault == b.fault
    for c_live, c_log, c_again in zip(live.commands, recorded, again.commands, strict=False):
        # the log holds the live commands as the frame carried them (0.05 % spool steps)
        np.testing.assert_allclose(c_log.spool, c_live.spool, atol=2.5e-4 + 1e-12)
        np.testing.assert_array_equal(c_again.spool, c_live.spool)
    assert len(recorded) == n


def test_replay_reproduces_a_fault(tmp_path: Path) -> None:
    boom = breaker.load_boom("x88_540r")
    path = tmp_path / "run.blf"
    cfg = CanConfig(channel=channel(), realtime=False, log_path=str(path), reply_timeout_s=0.05)
    with VirtualBoomNode(ScriptedPlant(boom), config=cfg) as node, CanPlant(boom, cfg) as plant:
        for k in range(40):
            if k == 15:
                node.frozen.add("ChamberPressures2")
            plant.write(HoldController(_goal(boom)).step(plant.read()))
            plant.advance()
        live_fault, live_cycle = plant.fault, plant.watchdog.fault_cycle
    assert live_fault is not None and "alive counter stopped" in live_fault
    with LogReplayPlant(boom, path) as replay:
        while not replay.finished:
            replay.write(HoldController(_goal(boom)).step(replay.read()))
            replay.advance()
        assert replay.watchdog.fault == live_fault
        assert replay.watchdog.fault_cycle == live_cycle


def test_replay_past_the_end_and_empty_log(tmp_path: Path) -> None:
    boom = breaker.load_boom("x88_540r")
    path = tmp_path / "run.asc"
    cfg = CanConfig(channel=channel(), realtime=False, log_path=str(path))
    with VirtualBoomNode(ScriptedPlant(boom), config=cfg), CanPlant(boom, cfg) as plant:
        run_loop(plant, HoldController(_goal(boom)), 3)
    with LogReplayPlant(boom, path) as replay:
        run_loop(replay, HoldController(_goal(boom)), 3)
        assert replay.finished
        with pytest.raises(PlantError, match="no further cycle"):
            replay.advance()
    empty = tmp_path / "empty.asc"
    empty.write_text("date Mon Dec 14 00:00:00.000 am 2026\nbase hex  timestamps absolute\n")
    with pytest.raises(PlantError):
        LogReplayPlant(boom, empty)
