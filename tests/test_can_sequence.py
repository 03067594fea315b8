"""The rock-breaking sequence over the virtual CAN bus: the same report as the direct loop, a log
that replays offline to the same controller decisions, and faults that stop the hammer."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from can_support import channel, no_open_buses  # noqa: F401

import breaker
from breaker.control.sequence import BreakingSequence
from breaker.model import boom_names
from breaker.model.site import default_site
from breaker.plants.can import CanConfig, CanPlant, LogReplayPlant, VirtualBoomNode
from breaker.plants.sim import Simulator
from breaker.runs.report import build_report
from breaker.runs.scenario import default_rock, run_target

TARGET = 35

# report keys and how far apart two runs of the same scenario may be ("within noise": the bus
# quantises spools to 0.05 %, pressures to 0.1 bar, angles to 2^-24 turn)
TOLERANCE = {
    "max_cartesian_error_m": 0.005,
    "static_error_m": 0.002,
    "approach_overshoot_m": 0.005,
    "max_tool_tilt_deg": 0.2,
    "contact_detection_delay_s": 0.03,
    "contact_force_error_rel": 0.02,
    "contact_force_overshoot_rel": 0.05,
    "blank_firing_s": 0.05,
}


@pytest.mark.parametrize("name", boom_names())
def test_sequence_over_can_gives_the_direct_report_and_replays(tmp_path: Path, name: str) -> None:
    boom = breaker.load_boom(name)
    site = default_site(boom.name)
    log = tmp_path / "run.blf"
    direct = run_target(boom, site, TARGET, seed=1)
    live = run_target(boom, site, TARGET, seed=1, can=True, can_log=str(log))
    a, b = build_report(direct), build_report(live)
    assert b["completed"] and b["outcome"] == a["outcome"] == "broken"
    assert b["grid_impacts"] == a["grid_impacts"] == 0
    assert b["faults"] == a["faults"] == []
    for key, tol in TOLERANCE.items():
        if a[key] is None:
            assert b[key] is None, key
        else:
            assert b[key] == pytest.approx(a[key], abs=tol), key

    # offline: the recorded frames through a fresh sequence (force estimator, contact
    # detection, state machine) reproduce every decision of the live run, exactly, whatever the
    # timing (answers that come after the driver stopped waiting count from the command on, in
    # the live run as in its log)
    seq = _replay(boom, site, log, live)
    assert seq.result == live.sequence.result
    assert seq.events == live.sequence.events
    np.testing.assert_array_equal(np.array(seq.log.force), np.array(live.sequence.log.force))
    np.testing.assert_array_equal(np.array(seq.log.spool), np.array(live.sequence.log.spool))
    assert seq.log.hammer == live.sequence.log.hammer


def _replay(boom, site, log, live):  # type: ignore[no-untyped-def]
    """The recorded frames of ``log`` through a fresh sequence with the live run's settings."""
    seq = BreakingSequence(boom, site, config=live.sequence.config)
    seq.start(TARGET)
    with LogReplayPlant(boom, log) as replay:
        for k in range(live.time.size):
            if k:
                replay.advance()
            replay.write(seq.step(replay.read()))
    return seq


SENSORS = ("EncoderSlewPosition", "EncoderLiftPosition", "EncoderTiltPosition", "EncoderBreakerPosition",
           "ChamberPressures1", "ChamberPressures2")


@pytest.mark.parametrize(
    ("fault", "reason"),
    [
        ("sensor_nodes_dead", "missing for 3 cycles"),
        ("pressure_offset", "outside the plausible range"),
    ],
)
def test_fault_while_hammering_stops_the_hammer(fault: str, reason: str) -> None:
    """A fault during hammering: the right fault, hammer off and valves neutral within three
    cycles, and the hammer never runs without contact."""
    boom = breaker.load_boom("x88_540r")
    site = default_site(boom.name)
    seq = BreakingSequence(boom, site)
    seq.start(TARGET)
    rock = default_rock(site, TARGET, break_time=60.0)  # long enough to hammer when the fault hits
    # generous: lock-step returns as soon as the node answers; only dead nodes wait it out. Under
    # load a live node's answer that misses the wait arrives in the next cycle, and the dead
    # sensors' fault then reads "stale" instead of "missing": the bound is an event wait (the
    # answers), long enough for a descheduled node, short enough for the dead ones' 4 cycles
    cfg = CanConfig(channel=channel(), realtime=False, reply_timeout_s=1.5)
    sim = Simulator(boom, rocks=[rock], seed=2, q0=site.rest_q, control_period=seq.config.dt)
    injected = None
    hammering = 0
    with sim, VirtualBoomNode(sim, config=cfg) as node, CanPlant(boom, cfg) as plant:
        for k in range(int(60 / seq.config.dt)):
            truth = sim.truth
            if truth.hammer_on:
                assert truth.rocks[0].in_contact or injected is None, f"hammer on without contact, cycle {k}"
                hammering += 1
            if injected is None and hammering == 100:  # one second into hammering
                injected = k
                if fault == "sensor_nodes_dead":
                    node.silent.update(SENSORS)
                else:
                    node.offsets["ChamberPressures1.PressureBLift"] = 350e5  # a sensor gone high
            if injected is not None and k - injected > 4:
                # the hammer is off and the valves are commanded neutral (the spools then settle
                # at their own dynamics)
                assert not truth.hammer_on
                assert not node.applied.enable and not np.any(node.applied.spool)
                break
            plant.write(seq.step(plant.read()))
            plant.advance()
        assert injected is not None, "the sequence never hammered"
        wd = plant.watchdog
        assert wd.fault is not None and reason in wd.fault
        assert wd.fault_cycle is not None and wd.fault_cycle - injected <= 3
        assert not node.applied.enable and not node.applied.hammer_on
