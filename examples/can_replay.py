"""Serve one grid cell over the virtual CAN bus with a log, then replay the log offline.

Run: .venv/bin/python examples/can_replay.py

The replay feeds the recorded frames, cycle by cycle, to a fresh rock-breaking sequence (its
force estimator, contact detection and state machine): it takes the same decisions as live.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import breaker
from breaker.control.sequence import BreakingSequence
from breaker.model.site import default_site
from breaker.plants.can import LogReplayPlant
from breaker.runs.report import build_report
from breaker.runs.scenario import run_target


def main() -> None:
    """Run target 35 over CAN, print the report line, replay, compare."""
    boom = breaker.load_boom("x88_540r")
    site = default_site(boom.name)
    log = Path(tempfile.mkdtemp()) / "target35.blf"
    live = run_target(boom, site, 35, seed=1, can=True, can_log=str(log))
    report = build_report(live)
    print(f"live over CAN: {report['outcome']}, contact after {report['contact_detection_delay_s']:.3f} s, "
          f"force error {report['contact_force_error_rel']:.3f}")
    seq = BreakingSequence(boom, site, config=live.sequence.config)
    seq.start(35)
    with LogReplayPlant(boom, log) as replay:
        for k in range(live.time.size):
            if k:
                replay.advance()
            replay.write(seq.step(replay.read()))
    same = seq.result == live.sequence.result and seq.events == live.sequence.events
    print(f"replayed {live.time.size} cycles from {log}: same decisions as live: {same}")
    print(f"result: {seq.result}")


if __name__ == "__main__":
    main()
