"""``breaker check``: each check refuses its culprit in one line naming the element."""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from breaker.cli import main
from breaker.errors import ModelError, SiteError
from breaker.model import Boom, boom_names, urdf_path
from breaker.model.site import default_site, sites_dir
from breaker.runs.audit import audit, box_samples, check_strokes_over_box

REF = "x88_540r"


def _text(name: str = REF) -> str:
    return urdf_path(name).read_text()


def _write(tmp_path: Path, text: str, name: str = REF) -> Path:
    """The URDF text in ``tmp_path`` with the boom's DBC beside it (as the URDF names it)."""
    dbc = re.search(r'<breaker:can dbc="([^"]+)"', text)
    assert dbc is not None
    if not (tmp_path / dbc.group(1)).exists():
        shutil.copy(urdf_path(name).parent / dbc.group(1), tmp_path / dbc.group(1))
    path = tmp_path / f"{name}.urdf"
    path.write_text(text)
    return path


def _refused(capsys: pytest.CaptureFixture[str], argv: list[str]) -> str:
    assert main(argv) == 1
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and err.startswith("breaker check: error:")
    return err


@pytest.mark.parametrize("name", boom_names())
def test_shipped_booms_and_their_sites_pass(name: str, capsys: pytest.CaptureFixture[str]) -> None:
    site = sites_dir() / f"{name}.toml"
    assert main(["check", str(urdf_path(name)), "--site", str(site)]) == 0
    out = capsys.readouterr().out
    assert out.startswith("OK") and out.count("\n") == 1 and f"site '{name}'" in out


def test_a_file_in_millimetres_gets_a_hint_at_units(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    def milli(m: re.Match[str]) -> str:
        return f'{m.group(1)}="{" ".join(str(1000.0 * float(x)) for x in m.group(2).split())}"'

    text = re.sub(r'\b(xyz|diameter|min|max|length)="([^"]+)"', milli, _text())
    text = re.sub(r'(<box size)="([^"]+)"', milli, text)
    err = _refused(capsys, ["check", str(_write(tmp_path, text))])
    # named at the first offset of a thousand times a boom's size (before any layer reads it),
    # else at the tool tip's reach
    assert ("<origin>" in err or "tool 'tool_tip'" in err) and "millimetres" in err


def test_a_missing_friction_element_is_named(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    text = re.sub(r"\s*<breaker:friction[^>]*/>", "", _text(), count=1)  # the slew motor's
    err = _refused(capsys, ["check", str(_write(tmp_path, text))])
    assert "slew_motor" in err and "friction" in err


def test_a_tool_axis_that_never_points_down_is_named(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    text = _text().replace('<breaker:tool link="tool_tip" axis="1 0 0"/>', '<breaker:tool link="tool_tip" axis="-1 0 0"/>')
    err = _refused(capsys, ["check", str(_write(tmp_path, text))])
    assert "breaker:tool" in err and "no vertical-hammer workspace" in err


def test_a_dbc_signal_too_narrow_for_a_joint_range_is_named(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    text = _text().replace('<limit lower="-3.46" upper="-1.659"', '<limit lower="-0.05" upper="1.25"')
    Boom.from_xml(text)  # the model takes the range: the refusal below is the DBC's, not the URDF's
    err = _refused(capsys, ["check", str(_write(tmp_path, text))])
    assert "EncoderBreakerPosition" in err and "joint 'breaker'" in err


def test_a_joint_no_dbc_signal_carries_is_named(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    dbc = (urdf_path(REF).parent / "breaker_canopen.dbc").read_text()
    line = 'BA_ "BreakerRole" SG_ 419 Position "q:tilt";\n'
    assert line in dbc
    (tmp_path / "breaker_canopen.dbc").write_text(dbc.replace(line, ""))
    err = _refused(capsys, ["check", str(_write(tmp_path, _text()))])
    assert "q:tilt" in err and "no signal" in err


def test_an_actuator_no_dbc_signal_carries_is_named(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    dbc = (urdf_path(REF).parent / "breaker_canopen.dbc").read_text()
    roles = re.findall(r'BA_ "BreakerRole" SG_ \d+ \w+ "spool:lift_cylinder";\n', dbc)
    assert len(roles) == 1
    (tmp_path / "breaker_canopen.dbc").write_text(dbc.replace(roles[0], ""))
    err = _refused(capsys, ["check", str(_write(tmp_path, _text()))])
    assert "spool:lift_cylinder" in err


def test_a_site_for_another_boom_is_named(capsys: pytest.CaptureFixture[str]) -> None:
    err = _refused(capsys, ["check", str(urdf_path(REF)), "--site", str(sites_dir() / "mc_compact.toml")])
    assert "site key 'boom'" in err and "'mc_compact'" in err
    with pytest.raises(SiteError):
        audit(Boom.from_urdf(urdf_path(REF)), default_site("mc_compact"))


def _spanning(lower: float, upper: float) -> str:
    """The tilt cylinder's base eye moved from the boom to the slew housing: it spans lift and tilt."""
    text = _text()
    old = '<breaker:eye end="base" link="boom" xyz="1.22431 0.277837 0"/>'
    assert old in text
    text = text.replace(old, '<breaker:eye end="base" link="slew_housing" xyz="0.3 0 1.9"/>')
    old = '<breaker:stroke min="1.25" max="2.05"/>'
    assert old in text
    return text.replace(old, f'<breaker:stroke min="{lower:.6f}" max="{upper:.6f}"/>')


def test_a_spanning_cylinder_leaving_its_limits_off_mid_range_is_named() -> None:
    """Limits that hold with the other joints at mid-range (what loading checks) but not in the box."""
    wide = Boom.from_xml(_spanning(0.1, 20.0))
    k = wide.actuator_names.index("tilt_cylinder")
    mid = 0.5 * (wide.q_lower + wide.q_upper)
    qs = np.tile(mid, (41, 1))
    qs[:, 2] = np.linspace(wide.q_lower[2], wide.q_upper[2], 41)
    c = np.array([wide.strokes(q)[k] for q in qs])
    b = Boom.from_xml(_spanning(float(c.min()) - 1e-3, float(c.max()) + 1e-3))  # loading accepts it
    c_box = np.array([b.strokes(q)[k] for q in box_samples(b)])
    assert c_box.min() < c.min() - 1e-3 or c_box.max() > c.max() + 1e-3  # independent of the check
    with pytest.raises(ModelError, match=r"actuator .tilt_cylinder.*exact range.*% of the joint box") as err:
        check_strokes_over_box(b, box_samples(b))
    assert "\n" not in str(err.value)


def test_a_velocity_limit_far_beyond_the_valves_is_named(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    text = _text()
    lift = re.search(r'<limit lower="[^"]+" upper="[^"]+" velocity="0.2"', text)
    assert lift is not None
    text = text.replace(lift.group(0), lift.group(0).replace('velocity="0.2"', 'velocity="0.5"'))
    err = _refused(capsys, ["check", str(_write(tmp_path, text))])
    assert "joint 'lift' <limit velocity>" in err and "0.5" in err


def test_joint_speed_capacity_is_the_pump_or_valve_flow_over_the_area() -> None:
    """The reference boom's lift: one cylinder, J_c diagonal; its pump (120 l/min) is smaller
    than the valve at the supply's drop, so dq/dt = Q_pump / (A |dc/dq|), the slower way being
    the piston side (A1 > A2). Numbers from the URDF text, the lever from finite differences."""
    boom = Boom.from_urdf(urdf_path(REF))
    text = _text()
    pump = float(re.search(r'pump_flow="([^"]+)"', text).group(1))  # type: ignore[union-attr]
    from breaker.runs.audit import joint_speed_capacity

    for q in box_samples(boom, 8)[-8:]:
        i = boom.joint_names.index("lift")
        k = [a.joint for a in boom.actuators].index("lift")
        h = 1e-6
        e = np.zeros(boom.nq)
        e[i] = h
        lever = abs(boom.strokes(q + e)[k] - boom.strokes(q - e)[k]) / (2 * h)
        bore = boom.actuators[k].bore_m  # type: ignore[attr-defined]
        expected = pump / (np.pi * bore**2 / 4 * lever)
        assert joint_speed_capacity(boom, q)[i] == pytest.approx(expected, rel=1e-6)


def test_the_summary_reports_velocity_limits_above_the_valves() -> None:
    out = audit(Boom.from_urdf(urdf_path(REF))).summary()
    assert "velocity limits above the valves' flow: lift in 100 %" in out


def test_a_feed_force_the_cylinders_cannot_push_is_named(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    site = (sites_dir() / f"{REF}.toml").read_text()
    feed = re.search(r"feed_force_n = [0-9.e+]+", site)
    assert feed is not None
    path = tmp_path / "site.toml"
    path.write_text(site.replace(feed.group(0), "feed_force_n = 400000.0"))
    err = _refused(capsys, ["check", str(urdf_path(REF)), "--site", str(path)])
    assert "site key 'hammer.feed_force_n'" in err and "cells [" in err and "_cylinder'" in err


def test_feed_force_margins_follow_virtual_work() -> None:
    """The torques that hold gravity and the rock's push are the gradient of the potential
    V(q) - F z_tool(q) (finite differences of Pinocchio's potential energy and the tool height);
    the forces the least-norm split of them; the share against p_s A1 - p_t A2 or p_s A2 - p_t A1."""
    import pinocchio as pin

    from breaker.kinematics.closed_form import ClosedFormIK
    from breaker.runs.audit import feed_force_margins

    boom = Boom.from_urdf(urdf_path(REF))
    site = default_site(REF)
    margins = feed_force_margins(boom, site)
    h = boom.hydraulics
    data = boom.model.createData()
    for n in (11, 35, 66):
        q = ClosedFormIK(boom).solve(site.cell_target(n, site.rock_top_z_m))

        def potential(x: np.ndarray) -> float:
            return float(pin.computePotentialEnergy(boom.model, data, x)) - site.feed_force_n * float(boom.tool_position(x)[2])

        tau = np.array([(potential(q + 1e-6 * e) - potential(q - 1e-6 * e)) / 2e-6 for e in np.eye(boom.nq)])
        f = np.linalg.lstsq(boom.actuator_jacobian(q).T, tau, rcond=None)[0]
        shares = []
        for k, act in enumerate(boom.actuators):
            if act.kind != "cylinder":
                continue
            a1, a2 = boom.area_1[k], boom.area_2[k]
            cap = h.supply_pressure * a1 - h.tank_pressure * a2 if f[k] >= 0 else h.supply_pressure * a2 - h.tank_pressure * a1
            shares.append((abs(f[k]) / cap, act.name))
        use, name = max(shares)
        assert margins[n][0] == name
        assert margins[n][1] == pytest.approx(use, rel=1e-5)
