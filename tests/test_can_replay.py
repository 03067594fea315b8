"""A recorded run replays offline: the same samples, the same commands, the same fault."""

from __future__ import annotations

import threading
import time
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


class _LateNode(VirtualBoomNode):
    """Answers the SYNCs numbered in ``late`` only after ``delay_s`` (a node descheduled under
    load) and says when it has answered each SYNC."""

    def __init__(self, *args: object, late: set[int], delay_s: float, **kwargs: object):
        self.late, self.delay_s = late, delay_s
        self.answered_sync = threading.Condition()
        super().__init__(*args, **kwargs)  # type: ignore[arg-type]

    def _answer(self, s: object, counter: int) -> None:
        if self.syncs in self.late:
            time.sleep(self.delay_s)
        super()._answer(s, counter)  # type: ignore[arg-type]
        with self.answered_sync:
            self.answered_sync.notify_all()


def test_answers_after_the_reply_timeout_replay_as_the_controller_read_them(tmp_path: Path) -> None:
    """A node's answers that come after the driver stopped waiting, while the controller is
    still computing its command, count from the command on, live and in the replay alike
    (the live sample is the one the cycle's checks judged; the log puts them after the command):
    a lock-step run's log replays it exactly whatever the timing."""
    boom = breaker.load_boom("mc_compact")
    path = tmp_path / "run.blf"
    cfg = CanConfig(channel=channel(), realtime=False, log_path=str(path), reply_timeout_s=0.1)
    late = {10, 20, 21, 30}  # SYNC numbers (1 = the first); two in a row stay within stale_cycles
    ctrl = HoldController(_goal(boom))
    samples = []
    with _LateNode(ScriptedPlant(boom), config=cfg, late=late, delay_s=0.25) as node, CanPlant(boom, cfg) as plant:
        for _ in range(40):
            sample = plant.read()
            samples.append(sample)
            if node.syncs in late:
                with node.answered_sync:  # the late answers come in before the command goes out
                    node.answered_sync.wait(5.0)
            plant.write(ctrl.step(sample))
            plant.advance()
        assert plant.fault is None
        assert plant.late_frames >= len(late)  # the case happened (each late SYNC's answers held back)
    ctrl = HoldController(_goal(boom))
    with LogReplayPlant(boom, path) as replay:
        again = run_loop(replay, ctrl, len(samples))
    stale = 0
    for k, (a, b) in enumerate(zip(samples, again.samples, strict=True)):
        assert a.time == b.time, k
        np.testing.assert_array_equal(a.q, b.q, err_msg=f"cycle {k}")
        np.testing.assert_array_equal(a.p1, b.p1, err_msg=f"cycle {k}")
        np.testing.assert_array_equal(a.p2, b.p2, err_msg=f"cycle {k}")
        assert a.extra.keys() == b.extra.keys() and all(
            a.extra[x] == b.extra[x] or (np.isnan(a.extra[x]) and np.isnan(b.extra[x])) for x in a.extra
        ), k
        assert a.fault == b.fault, k
        stale += k and np.array_equal(a.q, samples[k - 1].q)
    # the boom moves every cycle: the first cycle of each run of late SYNCs reads the answers it
    # read the cycle before
    assert stale >= len({k for k in late if k - 1 not in late})
