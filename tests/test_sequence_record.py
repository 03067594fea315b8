"""The per-cycle log only records: with it off the sequence commands exactly the same, and a
resume from a hold far from standby returns there (it used to fault on tracking error)."""

from __future__ import annotations

import numpy as np

from breaker.control import BreakingSequence, Phase
from breaker.model import load_boom
from breaker.model.site import default_site
from breaker.plants.sim import Simulator
from breaker.runs.scenario import default_rock

BOOM = "x88_540r"
CELL = 11


def _drive(record: bool, until: Phase, max_cycles: int = 20000) -> tuple[BreakingSequence, Simulator, list[np.ndarray]]:
    boom, site = load_boom(BOOM), default_site(BOOM)
    seq = BreakingSequence(boom, site, record=record)
    seq.start(CELL)
    sim = Simulator(boom, rocks=[default_rock(site, CELL)], q0=site.rest_q, seed=7)
    spools = []
    for _ in range(max_cycles):
        cmd = seq.step(sim.read())
        spools.append(cmd.spool.copy())
        sim.write(cmd)
        sim.advance()
        if seq.phase is until:
            break
    return seq, sim, spools


def test_the_log_does_not_change_the_commands() -> None:
    """Through the unfold and the whole move above the cell (the move starts where the unfold ended)."""
    seq_on, sim_on, on = _drive(True, Phase.SETTLE)
    seq_off, sim_off, off = _drive(False, Phase.SETTLE)
    sim_on.close()
    sim_off.close()
    assert seq_on.phase is seq_off.phase is Phase.SETTLE
    assert len(on) == len(off)
    np.testing.assert_array_equal(np.array(on), np.array(off))


def test_resume_far_from_standby_without_the_log_returns_to_standby() -> None:
    seq, sim, _ = _drive(False, Phase.SETTLE)
    with sim:
        assert np.linalg.norm(sim.truth.tool_position - seq.standby_x[:3]) > seq.config.max_tracking_error_m
        seq.stop()
        sim.write(seq.step(sim.read()))
        sim.advance()
        assert seq.phase is Phase.HOLD
        seq.resume()
        for _ in range(6000):
            sim.write(seq.step(sim.read()))
            sim.advance()
            if seq.phase is Phase.STANDBY:
                break
        assert seq.phase is Phase.STANDBY and seq.faults == []
        assert np.max(np.abs(sim.truth.q - seq.standby_q)) < 0.02
