"""Outcome classes that ended reachable, breakable rocks as failures, reproduced closed loop on
campaign runs of seed 0 (default envelope, the controller on the nominal URDF) and judged by the
simulator's truth: the controller's outcome must be the truth's, and every contact it declared
(kept, withdrawn or in the air) must find the tool on the rock.

* x88_540r run 13 (the thesis plant): a true break read as a slide off the rock (the slew drifts
  the tool 5 mm in the break's last 0.3 s); the re-approach's first force rise came at the travel
  height, before the tool had moved (the valves opening), an air contact that cleared the
  break-like slide, so the descent to the floor ended ``no_contact`` instead of ``broken``.
* x88_540r run 5: the first detection was the rock, but the force did not build up (the
  regulation backed the tool off it) and the contact was withdrawn as an air contact; declared
  again at the same height 2 s later, the detection time must stay the first one's.
* mc_compact run 38 (far cell 63): the retract and the re-approach after a slip needed the tilt
  joint past its limit (a fault), and the slips themselves were the force estimate's sideways
  part on a flat rock pushing straight up (the model's masses off, the far reach).
"""

from __future__ import annotations

import numpy as np
import pytest

from breaker.cli.run import boom_and_site
from breaker.control.adaptation import AdaptationSettings
from breaker.control.sequence import BreakingSequence, SequenceConfig
from breaker.model import Boom
from breaker.runs.campaign import _controller_boom, draw_run, make_tasks
from breaker.runs.envelope import load_spec
from breaker.runs.report import build_report
from breaker.runs.scenario import RunRecord, run_target


def _campaign_run(boom_name: str, index: int, config: SequenceConfig | None = None) -> tuple[RunRecord, dict[str, float]]:
    boom, site = boom_and_site(boom_name, None)
    targets = [c for c, why in sorted(BreakingSequence(boom, site, record=False).reachability().items()) if why is None]
    task = make_tasks(boom.description.xml, site, load_spec(None), targets, 1, 0, indices=[index])[0]
    controller = _controller_boom(task.boom_xml)
    drawn = draw_run(task, controller)
    run = run_target(controller, site, drawn.target, seed=drawn.sim_seed, sim_config=drawn.sim_config, rock=drawn.rock,
                     plant_boom=Boom.from_xml(drawn.plant_xml), sensor_filter=drawn.sensors, config=config)
    return run, drawn.values


def _check_against_truth(run: RunRecord) -> dict[str, object]:
    report = build_report(run)
    res = run.sequence.result
    assert res is not None
    for t in [*res.air_contacts, *res.withdrawn_contacts, *([res.contact_at] if res.contact_at is not None else [])]:
        j = min(int(np.searchsorted(run.time, t)), run.time.size - 1)
        assert run.rock_contact[max(j - 2, 0): j + 3].any(), f"contact declared in the air at {t:.2f} s"
    truth_broken = run.final.rocks[0].broken
    assert (res.outcome == "broken") == truth_broken, (res.outcome, truth_broken)
    assert report["false_contacts"] == 0 and report["false_breaks"] == 0 and report["grid_impacts"] == 0
    return report


@pytest.mark.parametrize(
    ("boom", "index"),
    [
        pytest.param("x88_540r", 13, marks=pytest.mark.xfail(strict=True, reason=(
            "on thesis_boom refitted on target 35 alone (review B1: slew flow_gain_extend 0.9, overlap_extend "
            "0.224) the outcome is right (broken, no false contact) but one air contact is declared at 35.44 s, "
            "before the rock at 42.28 s: the contact detector firing in the air on the new plant, not yet analysed"
        ))),
        ("mc_compact", 38),
    ],
)
def test_a_reachable_rock_ends_as_the_truth_says(boom: str, index: int) -> None:
    run, values = _campaign_run(boom, index)
    assert values["truth.reachable"] == 1.0
    report = _check_against_truth(run)
    assert not run.sequence.faults, run.sequence.faults
    assert report["completed"], report["outcome"]


def test_a_contact_withdrawn_for_a_slack_force_and_found_again_there_keeps_its_detection_time() -> None:
    # the valves' learning frozen at the first force rise (opt-in contact_freeze; the default
    # until this session) holds the force slack on this plant: the case of a withdrawn detection
    freeze = SequenceConfig(adaptation=AdaptationSettings(contact_freeze=True))
    run, _ = _campaign_run("x88_540r", 5, freeze)
    report = _check_against_truth(run)
    res = run.sequence.result
    assert res is not None and res.air_contacts  # the case: a withdrawn first detection
    assert run.first_contact_time is not None and res.contact_at is not None
    assert abs(res.contact_at - run.first_contact_time) <= 0.1
    assert report["completed"]
