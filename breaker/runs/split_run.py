"""A run whose controller and simulator stood in two processes: its report from both halves.

Over a bus that crosses processes (``breaker run --can --interface remote`` against ``breaker
sim-node``) the controller knows its plan, phases and detections, and only the node's process
knows the simulator's truth. The controller writes its half (:func:`controller_record`, in the
``record`` of its ``--report`` file); the node, which ends last, keeps the truth of every SYNC
it answered and joins the two (:func:`split_report`): the report of
:func:`~breaker.runs.report.build_report`, every metric computed by that one code, as if the
run had been one process.
"""

from __future__ import annotations

import dataclasses
from typing import Any, cast

import numpy as np

from breaker.control.sequence import BreakingSequence
from breaker.control.sequence.result import CycleLog, TargetResult
from breaker.errors import InvalidParameter
from breaker.model import Boom
from breaker.model.site import Site
from breaker.plants.sim import SimTruth
from breaker.runs.report import build_report
from breaker.runs.scenario import record_from_truths

#: The controller's per-cycle log entries the report reads.
LOG_FIELDS = ("time", "phase", "x0", "force")


def _result(r: TargetResult) -> dict[str, Any]:
    return dataclasses.asdict(r)


def controller_record(sequence: BreakingSequence, finished: bool) -> dict[str, Any]:
    """The controller's half of a run, plain JSON data: its per-cycle log (time (s), phase,
    nominal ``x0`` (m, rad), force estimate (N, N m)), every target's result, its faults, and
    whether the sequence finished (not cut by the time budget)."""
    lg = sequence.log
    return {
        "target": sequence.target,
        "finished": bool(finished),
        "log": {
            "time": [float(t) for t in lg.time],
            "phase": list(lg.phase),
            "x0": np.asarray(lg.x0, dtype=float).reshape(len(lg.x0), -1).tolist(),
            "force": np.asarray(lg.force, dtype=float).reshape(len(lg.force), -1).tolist(),
        },
        "result": None if sequence.result is None else _result(sequence.result),
        "results": [_result(r) for r in sequence.results],
        "faults": list(sequence.faults),
    }


@dataclasses.dataclass
class RecordedSequence:
    """The controller after a run, as :func:`controller_record` wrote it: what
    :func:`~breaker.runs.report.build_report` reads of a :class:`BreakingSequence`."""

    log: CycleLog
    result: TargetResult | None
    results: list[TargetResult]
    faults: list[str]

    @property
    def report(self) -> dict[str, object] | None:
        """The controller's own summary of the last target."""
        return None if self.result is None else self.result.as_dict()

    @classmethod
    def from_record(cls, record: dict[str, Any]) -> RecordedSequence:
        """From :func:`controller_record`'s data.

        Raises:
            InvalidParameter: The record lacks a log entry or its entries differ in length.
        """
        log = record.get("log")
        if not isinstance(log, dict) or any(k not in log for k in LOG_FIELDS):
            raise InvalidParameter("controller record", sorted(log) if isinstance(log, dict) else log,
                                   f"a log with {', '.join(LOG_FIELDS)}")
        n = {len(log[k]) for k in LOG_FIELDS}
        if len(n) != 1:
            raise InvalidParameter("controller record log lengths", sorted(n), "one length for every entry")
        lg = CycleLog(
            time=[float(t) for t in log["time"]], phase=[str(p) for p in log["phase"]],
            x0=[np.asarray(x, dtype=float) for x in log["x0"]], force=[np.asarray(f, dtype=float) for f in log["force"]],
        )
        res = record.get("result")
        return cls(lg, None if res is None else TargetResult(**res), [TargetResult(**r) for r in record.get("results", [])],
                   [str(f) for f in record.get("faults", [])])


def split_report(
    boom: Boom, site: Site, record: dict[str, Any], truths: list[SimTruth], final: SimTruth
) -> dict[str, Any]:
    """The run's report from the controller's record and the truth of every SYNC the node
    answered (``truths[k]`` right after the read that answered SYNC ``k``; the controller's
    sample ``k``), aligned by time as in one process.

    Raises:
        InvalidParameter: The record is not :func:`controller_record`'s, or there is no truth.
    """
    if not truths:
        raise InvalidParameter("truths", 0, "the truth of at least one SYNC answered")
    seq = RecordedSequence.from_record(record)
    target = record.get("target")
    if not isinstance(target, int):
        raise InvalidParameter("controller record target", target, "the cell number served")
    run = record_from_truths(boom, site, target, cast(BreakingSequence, seq), truths, final,
                             timed_out=not record.get("finished", False))
    return build_report(run)
