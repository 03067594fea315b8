"""Contact evidence a wrong model cannot fake, closed loop on a plant that differs from the model
(the simulator's truth judges: ``rock_contact`` and the true first contact time).

The plant is campaign run 0 of seed 0 on the default envelope: the thesis plant
(``urdf/plants/thesis_boom.urdf``) perturbed, its lift valve's overlap about 0.04 of travel
narrower than the controller's URDF and its flow gains per side different. With the URDF's overlap
compensated the lift hunts across the deadband in free air (+-3 cm, the force estimate swinging
+-7 kN): before this evidence, contact was "detected" 0.6 m above the rock nine times on end and
the target ended ``no_hold``.
"""

from __future__ import annotations

import numpy as np

from breaker.cli.run import boom_and_site
from breaker.control.sequence import BreakingSequence
from breaker.model import Boom
from breaker.runs.campaign import _controller_boom, draw_run, make_tasks
from breaker.runs.envelope import load_spec
from breaker.runs.report import build_report
from breaker.runs.scenario import run_target


def test_a_hunting_plant_gives_no_contact_in_the_air():
    boom, site = boom_and_site("x88_540r", None)
    targets = [c for c, why in sorted(BreakingSequence(boom, site, record=False).reachability().items()) if why is None]
    task = make_tasks(boom.description.xml, site, load_spec(None), targets, 1, 0, indices=[0])[0]
    controller = _controller_boom(task.boom_xml)
    drawn = draw_run(task, controller)
    plant = Boom.from_xml(drawn.plant_xml)
    names = [a.name for a in controller.actuators]
    k = names.index("lift_cylinder")
    model_lift = controller.hydraulics.actuators[k].valve
    plant_lift = plant.hydraulics.actuators[k].valve
    assert plant_lift.overlap_extend < model_lift.overlap_extend - 0.03  # the case: narrower
    run = run_target(controller, site, drawn.target, seed=drawn.sim_seed, sim_config=drawn.sim_config, rock=drawn.rock,
                     plant_boom=plant, sensor_filter=drawn.sensors)
    report = build_report(run)
    res = run.sequence.result
    assert res is not None
    # every contact the controller declared, kept or withdrawn, found the tool on the rock
    for t in [*res.air_contacts, *res.withdrawn_contacts, *([res.contact_at] if res.contact_at is not None else [])]:
        j = min(int(np.searchsorted(run.time, t)), run.time.size - 1)
        assert run.rock_contact[max(j - 2, 0): j + 3].any(), f"contact declared in the air at {t:.2f} s"
    assert report["false_contacts"] == 0 and report["false_breaks"] == 0
    assert report["completed"], report["outcome"]
    # the threshold the settle sized from the free-air spread of the estimate
    det, noise = run.sequence.parts.detector, run.sequence.parts.noise
    assert det.on_threshold >= run.sequence.config.contact_spread_factor * float(noise.spread[0])
    assert det.on_threshold >= run.sequence.config.contact_on_fraction * site.feed_force_n
    # the adaptation narrowed the lift's compensation towards the plant's (both sides)
    ad = run.sequence.parts.actuator.adaptation
    assert ad is not None
    assert abs(ad.overlap_pos[k] - plant_lift.overlap_extend) < abs(model_lift.overlap_extend - plant_lift.overlap_extend)
