"""A bad URDF never yields a model: each broken input gets a ModelError naming element and value."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

import breaker
from breaker.cli import main
from tests.conftest import Xml, urdf_file

GOOD = urdf_file("x88_540r").read_text()


def broken(old: str, new: str) -> str:
    assert old in GOOD, old
    return GOOD.replace(old, new, 1)


CASES = {
    "malformed xml": ("<robot name", "<robot name<", "xml", "not well-formed"),
    "unknown parent link": (
        '<parent link="arm"/>',
        '<parent link="forearm"/>',
        "joint 'breaker'",
        "forearm",
    ),
    "non-positive mass": ('<mass value="550"/>', '<mass value="-550"/>', "link 'arm'", "-550"),
    "missing mass": ('<mass value="900"/>', "", "link 'boom'", "no <mass>"),
    "inertia not positive definite": (
        '<inertia ixx="15" iyy="221.8333" izz="221.8333"',
        '<inertia ixx="-15" iyy="221.8333" izz="221.8333"',
        "link 'arm'",
        "positive definite",
    ),
    "inertia breaks triangle inequality": (
        '<inertia ixx="1200" iyy="150" izz="1200"',
        '<inertia ixx="100" iyy="150" izz="1200"',
        "link 'hammer'",
        "triangle",
    ),
    "joint without limits": (
        '<limit lower="-2.342" upper="-0.647" velocity="0.3" effort="200000"/>',
        "",
        "joint 'tilt'",
        "no <limit>",
    ),
    "missing actuator for an actuated joint": (
        '<breaker:actuator name="breaker_cylinder" kind="cylinder" joint="breaker">',
        '<breaker:actuator name="breaker_cylinder" kind="cylinder" joint="tilt">',
        "joint 'breaker'",  # two actuators on tilt are allowed (twins); breaker has none
        "no <breaker:actuator joint=...> drives it",
    ),
    "eye on a link that does not exist": (
        '<breaker:eye end="rod" link="arm"',
        '<breaker:eye end="rod" link="stick"',
        "actuator 'tilt_cylinder'",
        "stick",
    ),
    "eye on a link the cylinder does not span": (
        '<breaker:eye end="rod" link="arm" xyz="-0.530292 0.145913 0"/>',
        '<breaker:eye end="rod" link="boom" xyz="-0.530292 0.145913 0"/>',
        "actuator 'tilt_cylinder'",
        "either side of joint 'tilt'",
    ),
    "stroke limits cannot produce the joint limits": (
        '<breaker:stroke min="1.30" max="2.10"/>',
        '<breaker:stroke min="1.30" max="1.90"/>',
        "actuator 'lift_cylinder'",
        "need strokes outside",
    ),
    "rod not smaller than bore (non-positive annulus area)": (
        '<breaker:rod diameter="0.090"/>',
        '<breaker:rod diameter="0.140"/>',
        "actuator 'tilt_cylinder'",
        "rod diameter must be smaller",
    ),
    "zero bore": (
        '<breaker:bore diameter="0.125"/>',
        '<breaker:bore diameter="0"/>',
        "actuator 'breaker_cylinder'",
        "positive",
    ),
    "unknown actuator kind": (
        'kind="motor"',
        'kind="electric"',
        "actuator 'slew_motor'",
        "electric",
    ),
    "actuator on unknown joint": (
        'joint="slew">',
        'joint="swing">',
        "actuator 'slew_motor'",
        "swing",
    ),
    "no tool element": (
        '<breaker:tool link="tool_tip" axis="1 0 0"/>',
        "",
        "breaker:tool",
        "exactly one",
    ),
    "non-numeric attribute": (
        '<mass value="2500"/>',
        '<mass value="heavy"/>',
        "link 'hammer'",
        "heavy",
    ),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_broken_urdf_is_refused_with_element_and_value(case: str) -> None:
    old, new, element, fragment = CASES[case]
    with pytest.raises(breaker.errors.ModelError) as err:
        breaker.Boom.from_xml(broken(old, new))
    assert err.value.element == element
    assert fragment in str(err.value)


def test_missing_actuator_metadata_is_refused() -> None:
    start = GOOD.index('  <breaker:actuator name="tilt_cylinder"')
    end = GOOD.index("</breaker:actuator>", start) + len("</breaker:actuator>")
    with pytest.raises(breaker.errors.ModelError) as err:
        breaker.Boom.from_xml(GOOD[:start] + GOOD[end:])
    assert err.value.element == "joint 'tilt'"
    assert "no <breaker:actuator" in str(err.value)


def test_missing_file_is_refused(tmp_path: Path) -> None:
    with pytest.raises(breaker.errors.ModelError) as err:
        breaker.Boom.from_urdf(tmp_path / "nope.urdf")
    assert err.value.element == "file"


def test_good_files_pass(boom_name: str) -> None:
    boom = breaker.Boom.from_urdf(urdf_file(boom_name))
    moving = Xml(boom_name).root.findall("joint[@type='revolute']")  # read independently
    assert boom.nq == len(moving) >= 4


def test_check_prints_one_ok_line(capsys: pytest.CaptureFixture[str], boom_name: str) -> None:
    assert main(["check", str(urdf_file(boom_name))]) == 0
    out = capsys.readouterr().out.strip().splitlines()
    assert len(out) == 1 and out[0].startswith("OK ")


@pytest.mark.parametrize(
    "case", ["non-positive mass", "malformed xml", "eye on a link that does not exist"]
)
def test_check_prints_one_error_line_and_exits_1(tmp_path: Path, case: str) -> None:
    old, new, element, fragment = CASES[case]
    path = tmp_path / "bad.urdf"
    path.write_text(broken(old, new))
    proc = subprocess.run(
        [sys.executable, "-m", "breaker.cli", "check", str(path)],
        capture_output=True,
        text=True,
        check=False,
    )
    assert proc.returncode == 1
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1, proc.stderr
    assert element in lines[0] and fragment in lines[0]
    assert "Traceback" not in proc.stderr


def test_info_json_is_a_real_summary(
    capsys: pytest.CaptureFixture[str], boom: breaker.Boom
) -> None:
    import json

    assert main(["info", str(urdf_file(boom.name)), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert [j["name"] for j in data["joints"]] == list(boom.joint_names)
    q = boom.neutral()
    assert data["posture"]["gravity_torque_nm"] == pytest.approx(boom.gravity(q).tolist())
    # the holding forces reproduce the gravity torques through J_c^T
    import numpy as np

    f = np.array(data["posture"]["holding_force"])
    np.testing.assert_allclose(boom.actuator_jacobian(q).T @ f, boom.gravity(q), atol=1e-6)
