"""Several actuators of one joint on ONE valve section (``<breaker:valve shared_with=...>``).

References: the orifice law of the one valve (the members' flows add up to it and part by the
areas), the separate-valve twin boom (mirror twins on one valve of twice the flow are the same
machine), and the statics of the joint (the members' forces add up to the gravity torque).
"""

from __future__ import annotations

import math
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

import breaker
from breaker.control.deadband import compensation_for
from breaker.errors import ModelError
from breaker.plants.sim import SimConfig, Simulator
from breaker.runs.audit import audit
from breaker.signals import Command
from tests.conftest import urdf_file

TWIN = "ql_twin"
_RIGHT_VALVE = re.compile(r'(<breaker:actuator name="lift_cylinder_right".*?)<breaker:valve [^>]*/>', re.S)
_LEFT_VALVE = re.compile(r'(<breaker:actuator name="lift_cylinder_left".*?<breaker:valve )nominal_flow="([^"]+)"', re.S)


def shared_text(bore_right: float | None = None) -> str:
    """ql_twin with both lift cylinders on the left one's valve, of twice its flow."""
    text = urdf_file(TWIN).read_text()
    text, n = _RIGHT_VALVE.subn(r"\1", text)
    assert n == 1
    m = _LEFT_VALVE.search(text)
    assert m is not None
    flow = 2.0 * float(m.group(2))
    text = text[: m.start(2) - len('nominal_flow="')] + f'shared_with="lift_cylinder_right" nominal_flow="{flow!r}"' + text[m.end(2) + 1 :]
    if bore_right is not None:
        right = re.compile(r'(<breaker:actuator name="lift_cylinder_right".*?<breaker:bore diameter=")[^"]+', re.S)
        text, n = right.subn(rf"\g<1>{bore_right!r}", text)
        assert n == 1
    return text


def _index(boom: breaker.Boom, name: str) -> int:
    return boom.actuator_names.index(name)


def test_mirror_twins_on_one_valve_are_the_twins_on_two_half_valves() -> None:
    separate = breaker.load_boom(TWIN).hydraulics
    shared = breaker.Boom.from_xml(shared_text()).hydraulics
    assert shared.shared_valves == (("lift_cylinder_left", "lift_cylinder_right"),)
    assert separate.shared_valves == ()
    for a, b in zip(separate.actuators, shared.actuators, strict=True):
        assert a == b


def test_the_members_flows_add_up_to_the_one_valve_and_part_by_the_areas() -> None:
    whole = breaker.load_boom(TWIN).hydraulics.actuator("lift_cylinder_left").valve
    q_whole = 2.0 * whole.nominal_flow  # the shared valve's written flow
    boom = breaker.Boom.from_xml(shared_text(bore_right=0.09))
    h = boom.hydraulics
    left, right = _index(boom, "lift_cylinder_left"), _index(boom, "lift_cylinder_right")
    spec = {a.name: a for a in boom.description.actuators}
    a1 = {n: math.pi * spec[n].bore_m**2 / 4 for n in ("lift_cylinder_left", "lift_cylinder_right")}
    a2 = {n: a1[n] - math.pi * spec[n].rod_m**2 / 4 for n in a1}
    dp = 7.0e6
    for spool, areas in ((0.9, a1), (-0.9, a2)):
        flows = {}
        for k in (left, right):
            v = h.actuators[k].valve
            flows[boom.actuator_names[k]] = v.flow_gain(spool) * v.flow_coefficient * v.opening(spool) * math.sqrt(dp)
        v0 = h.actuators[left].valve
        total = whole.flow_gain(spool) * q_whole / math.sqrt(v0.nominal_pressure_drop) * v0.opening(spool) * math.sqrt(dp)
        assert sum(flows.values()) == pytest.approx(total, rel=1e-12)
        ratio = flows["lift_cylinder_left"] / flows["lift_cylinder_right"]
        assert ratio == pytest.approx(areas["lift_cylinder_left"] / areas["lift_cylinder_right"], rel=1e-12)


def test_the_controller_sends_one_set_point_to_the_valve() -> None:
    boom = breaker.Boom.from_xml(shared_text())
    left, right = _index(boom, "lift_cylinder_left"), _index(boom, "lift_cylinder_right")
    v = np.zeros(len(boom.actuators))
    v[left], v[right] = 0.02, 0.01
    u = compensation_for(boom).spool(v)
    assert u[left] == u[right]
    u_own = compensation_for(breaker.load_boom(TWIN)).spool(v)
    assert u_own[left] != u_own[right]
    assert min(u_own[left], u_own[right]) < u[left] < max(u_own[left], u_own[right])


def test_the_simulator_moves_a_shared_valve_twin_like_the_two_valve_one() -> None:
    cfg = SimConfig(friction=False, leakage=False, ideal_sensors=True, grid=False)
    runs = []
    for boom in (breaker.load_boom(TWIN), breaker.Boom.from_xml(shared_text())):
        sim = Simulator(boom, cfg)
        q0 = sim.truth.q.copy()
        comp = compensation_for(boom)
        left = _index(boom, "lift_cylinder_left")
        v = np.zeros(len(boom.actuators))
        v[left] = 0.02
        v[_index(boom, "lift_cylinder_right")] = 0.02
        for _ in range(150):
            sim.write(Command(comp.spool(v), enable=True))
            sim.advance()
        t = sim.truth
        i = boom.actuators[left].index
        jc = boom.actuator_jacobian(t.q)
        runs.append((t.q.copy(), t.p1.copy(), t.p2.copy()))
        assert t.p1[left] == pytest.approx(t.p1[_index(boom, "lift_cylinder_right")], rel=1e-9)
        assert abs(t.q[i] - q0[i]) > 1e-3  # it moved
        assert jc[left, i] != 0.0
    (q_a, p1_a, p2_a), (q_b, p1_b, p2_b) = runs
    np.testing.assert_allclose(q_b, q_a, atol=1e-9)
    np.testing.assert_allclose(p1_b, p1_a, rtol=1e-7)
    np.testing.assert_allclose(p2_b, p2_a, rtol=1e-7)


def test_check_passes_a_shared_valve_boom(tmp_path: Path) -> None:
    src = urdf_file(TWIN)
    for f in src.parent.iterdir():
        if f.suffix in (".dbc", ".eds"):
            shutil.copy(f, tmp_path)
    path = tmp_path / "ql_shared.urdf"
    path.write_text(shared_text())
    assert audit(breaker.Boom.from_urdf(str(path))).boom.name == "ql_twin"


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (lambda t: t.replace('shared_with="lift_cylinder_right"', 'shared_with="lift_cylinder_middle"'),
         r"actuator 'lift_cylinder_left' breaker:valve.*other actuators.*'lift_cylinder_middle'"),
        (lambda t: t.replace('shared_with="lift_cylinder_right"', 'shared_with="tilt_cylinder"'),
         r"actuator 'lift_cylinder_left' breaker:valve.*one joint \('lift'; 'tilt_cylinder' drives 'tilt'\)"),
        (lambda t: t.replace('shared_with="lift_cylinder_right"', 'shared_with="lift_cylinder_left"'),
         r"actuator 'lift_cylinder_left' breaker:valve.*other actuators"),
        (lambda t: t.replace('shared_with="lift_cylinder_right"', 'shared_with=""'),
         r"shared_with must name"),
        (lambda t: urdf_file(TWIN).read_text().replace(
            '<breaker:valve nominal_flow="0.8e-3"', '<breaker:valve shared_with="lift_cylinder_right" nominal_flow="0.8e-3"', 1),
         r"actuator 'lift_cylinder_right' breaker:valve.*fed by the valve of 'lift_cylinder_left'"),
        (lambda t: _RIGHT_VALVE.sub(r"\1", urdf_file(TWIN).read_text()),
         r"actuator 'lift_cylinder_right' breaker:valve.*missing"),
    ],
)
def test_a_bad_shared_valve_is_refused_in_one_line(edit: object, match: str) -> None:
    text = edit(shared_text())  # type: ignore[operator]
    with pytest.raises(ModelError, match=match) as err:
        _ = breaker.Boom.from_xml(text).hydraulics
    assert "\n" not in str(err.value)
