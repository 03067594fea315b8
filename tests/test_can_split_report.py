"""The report of a run whose controller and simulator stood in two processes
(:mod:`breaker.runs.split_run`): the controller's record, through JSON as it crosses between
processes, joined with the simulator's truth of every cycle, gives exactly the report the same
run gives in one process."""

from __future__ import annotations

import json
import math

import pytest

import breaker
from breaker.control.sequence import BreakingSequence
from breaker.errors import InvalidParameter
from breaker.model.site import default_site
from breaker.plants.loop import run_loop
from breaker.plants.sim import SimConfig, Simulator
from breaker.runs.report import build_report
from breaker.runs.scenario import default_rock, record_from_truths
from breaker.runs.split_run import RecordedSequence, controller_record, split_report


def _same(a: object, b: object) -> bool:
    if isinstance(a, float) and isinstance(b, float) and math.isnan(a) and math.isnan(b):
        return True
    return a == b


def test_split_report_equals_the_one_process_report() -> None:
    boom = breaker.load_boom("x88_540r")
    site = default_site(boom.name)
    seq = BreakingSequence(boom, site)
    seq.start(35)
    sim = Simulator(boom, SimConfig(grid_top_z=site.grid_top_z_m), rocks=[default_rock(site, 35)], seed=3,
                    q0=site.rest_q)
    # far enough for free motion, the settle and the approach (the rest of the run is the same code)
    result = run_loop(sim, seq, round(25.0 / seq.config.dt), truth=lambda: sim.truth)
    result.raise_error()
    one = build_report(record_from_truths(boom, site, 35, seq, result.truths, sim.truth, timed_out=True))
    record = json.loads(json.dumps(controller_record(seq, finished=False)))
    two = split_report(boom, site, record, result.truths, sim.truth)
    assert set(one) == set(two)
    differ = {k: (one[k], two[k]) for k in one if not _same(one[k], two[k])}
    assert not differ, differ
    assert one["max_cartesian_error_m"] is not None and one["static_error_m"] is not None  # not vacuous


@pytest.mark.parametrize(
    "record",
    [{}, {"log": {"time": [0.0], "phase": []}}, {"log": {"time": [0.0], "phase": ["rest"], "x0": [[0, 0, 0, 0]], "force": []}}],
)
def test_a_record_that_is_not_the_controllers_is_refused(record: dict[str, object]) -> None:
    with pytest.raises(InvalidParameter):
        RecordedSequence.from_record(record)
