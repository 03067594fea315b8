"""``breaker drive --interface I --channel C``: the controller in real time on a CAN bus.

The boom's nodes are elsewhere: the machine (``--interface socketcan --channel can0``), or
``breaker sim-node`` in another process over ``breaker can-bus`` (``--interface remote --channel
ws://127.0.0.1:54701/``). The cycle is paced by the monotonic clock (SYNC every DBC period); the
process asks for SCHED_FIFO and one CPU where the system permits it and says once when not.

Overrun policy (:meth:`~breaker.plants.can.CanPlant._pace`): a SYNC that goes out more than one
period late is an overrun; the slots missed are skipped, never caught up in a burst; more than
``--overrun-limit`` overruns within 100 cycles latch a fault (valves neutral, hammer off).

Without ``--target`` the controller holds the boom still (valves enabled, spools neutral); with
it, the rock-breaking sequence serves that cell. ``--recover`` lets a fault (a node lost) be
recovered through NMT once every node's heartbeat is back; the valves are enabled again only
by the controller's next command. The end prints one JSON line ``drive: report {...}``:
cycles, lateness p50/p99/max (ms), overruns, faults and recoveries; ``--report`` writes it with,
for a ``--target``, the controller's record of the run (``record``: its half of the run's report,
:mod:`breaker.runs.split_run`).
"""

from __future__ import annotations

import argparse
import json
import threading
from typing import Any

import numpy as np

from breaker.cli._args import serving
from breaker.cli.run import boom_and_site
from breaker.model import DEFAULT_BOOM
from breaker.plants.can import CanConfig, CanPlant
from breaker.signals import Command, SensorSample

NAME = "drive"
HELP = "run the controller in real time against the boom's nodes on any python-can interface"


def _count(text: str) -> int:
    value = int(text)
    if value < 0:
        raise argparse.ArgumentTypeError(f"{value}: a count >= 0")
    return value


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Arguments of ``breaker drive``."""
    parser.add_argument("--interface", required=True, help="python-can interface (socketcan, remote, pcan, ...)")
    parser.add_argument("--channel", required=True, help="its channel (can0, ws://127.0.0.1:54701/, ...)")
    parser.add_argument("--bitrate", type=int, help="bit rate (bit/s); default the DBC's")
    parser.add_argument("--boom", default=DEFAULT_BOOM, help="shipped boom name or URDF path")
    parser.add_argument("--site", metavar="FILE", help="site TOML; the shipped site of the boom by default")
    parser.add_argument("--target", type=int, help="serve this grid cell (default: hold the boom still)")
    parser.add_argument("--cycles", type=_count, help="stop after this many cycles (default: until a signal)")
    parser.add_argument("--recover", action="store_true", help="recover a fault through NMT when the nodes are back")
    parser.add_argument("--lock-step", action="store_true",
                        help="no real-time pacing: each SYNC as soon as the nodes answered (simulated nodes)")
    parser.add_argument("--overrun-limit", type=_count, default=3, help="overruns tolerated within 100 cycles")
    parser.add_argument("--priority", type=int, default=50, help="SCHED_FIFO priority asked for (1..99)")
    parser.add_argument("--cpu", type=int, help="pin to this CPU (default: the last one)")
    parser.add_argument("--can-log", metavar="FILE", help="record all bus traffic (.blf, .asc, .log, .mf4)")
    parser.add_argument("--report", metavar="FILE", help="write the JSON report here too")


class HoldStill:
    """Valves enabled, spools neutral: the boom held where it is (disabled on a fault)."""

    def __init__(self, n: int):
        self.n = n

    def step(self, sample: SensorSample) -> Command:
        return Command(np.zeros(self.n), hammer_on=False, enable=sample.fault is None)


def lateness_stats(lateness: list[float], period: float) -> dict[str, Any]:
    """p50, p99 and max of the SYNC lateness (ms) and the deadline misses (later than a period)."""
    if not lateness:
        return {"p50_ms": None, "p99_ms": None, "max_ms": None, "deadline_misses": 0}
    a = np.asarray(lateness) * 1e3
    return {
        "p50_ms": round(float(np.percentile(a, 50)), 4),
        "p99_ms": round(float(np.percentile(a, 99)), 4),
        "max_ms": round(float(a.max()), 4),
        "deadline_misses": int(np.sum(a > period * 1e3)),
    }


def _finished(sequence: Any, hold: Any) -> bool:
    """As ``run_target``: the sequence holds, or served its target and is back at standby."""
    res = sequence.result
    return bool(sequence.phase is hold or (
        res is not None and res.outcome is not None and res.standby_at is not None and not sequence.busy
    ))


def event(kind: str, **info: Any) -> None:
    """One line ``drive event {json}`` on stdout."""
    print(f"drive event {json.dumps({'event': kind, **info})}", flush=True)


def drive(args: argparse.Namespace, realtime: bool) -> dict[str, Any]:
    """The control loop against the bus; the report."""
    from breaker.control.sequence import BreakingSequence

    boom, site = boom_and_site(args.boom, args.site)
    sequence = None
    controller: Any = HoldStill(len(boom.actuators))
    if args.target is not None:
        sequence = BreakingSequence(boom, site)
        sequence.start(args.target)
        controller = sequence
    cfg = CanConfig(
        interface=args.interface, channel=args.channel, bitrate=args.bitrate, realtime=realtime,
        overrun_limit=args.overrun_limit, log_path=args.can_log,
        # lock-step: the cycle waits for the answers (a node late under load is no lost node);
        # real time: the wait also ends at 0.9 of the period
        reply_timeout_s=2.0 if not realtime else 0.05, startup_timeout_s=5.0,
    )
    refused: list[str] = []
    with serving("drive", args.priority if realtime else 0, args.cpu, pin=realtime, refused=refused) as done:
        return _loop(args, boom, cfg, controller, sequence, done, realtime, refused)


def _loop(
    args: argparse.Namespace, boom: Any, cfg: CanConfig, controller: Any, sequence: Any,
    done: threading.Event, realtime: bool, refused: list[str],
) -> dict[str, Any]:
    """The cycles, until the budget, the sequence's end or a signal; the report."""
    from breaker.control.sequence import Phase

    faults: list[dict[str, Any]] = []
    last_ok = -1
    k = 0
    plant = CanPlant(boom, cfg)
    with plant:
        event("started", cycle=plant.cycle)
        while not done.is_set() and (args.cycles is None or k < args.cycles):
            sample = plant.read()
            if sample.fault is None:
                if plant.answered:
                    last_ok = plant.cycle
            elif not faults or faults[-1]["reason"] != sample.fault or faults[-1].get("recovered"):
                faults.append({"reason": sample.fault, "cycle": plant.watchdog.fault_cycle, "last_complete": last_ok})
                event("fault", **faults[-1])
            elif args.recover and plant.recover():
                faults[-1]["recovered"] = plant.cycle
                event("recovered", cycle=plant.cycle, reason=faults[-1]["reason"])
                sample = plant.read()
            plant.write(controller.step(sample))
            plant.advance()
            k += 1
            if k % 100 == 0:
                event("cycle", cycle=k)
            if sequence is not None and _finished(sequence, Phase.HOLD):
                break
        plant.write(Command.neutral(len(boom.actuators)))
        report: dict[str, Any] = {
            "interface": args.interface, "channel": str(args.channel), "realtime": realtime,
            "cycles": k, "period_ms": plant.control_period * 1e3,
            "lateness": lateness_stats(plant.lateness, plant.control_period), "overruns": plant.overruns,
            "faults": faults, "fault": plant.fault, "scheduler_refused": refused,
        }
    if sequence is not None:
        from breaker.runs.split_run import controller_record

        res = sequence.result
        report["outcome"] = None if res is None else res.outcome
        report["standby_reached"] = res is not None and res.standby_at is not None
        report["events"] = [str(e) for e in sequence.events][:50]
        # the controller's half of the run's report (the truth is the nodes'): sim-node's
        # --controller-report joins it with the simulator's truth (breaker.runs.split_run)
        report["record"] = controller_record(sequence, _finished(sequence, Phase.HOLD))
    return report


def run(args: argparse.Namespace) -> int:
    """Drive until the cycle budget, the sequence's end or a signal; print the report line."""
    report = drive(args, realtime=not args.lock_step)
    line = json.dumps({k: v for k, v in report.items() if k != "record"})
    print(f"drive: report {line}", flush=True)
    if args.report:
        with open(args.report, "w", encoding="utf-8") as f:
            f.write(json.dumps(report, indent=2) + "\n")
    return 0 if report["fault"] is None or (report["faults"] and report["faults"][-1].get("recovered")) else 1
