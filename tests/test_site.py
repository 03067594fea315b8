"""Site description: loading, validation, cell geometry, shipped poses against the boom model."""

from __future__ import annotations

import math
import re
import tomllib
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import breaker
from breaker.errors import BreakerError, SiteError, UnknownName, UnreachableTarget
from breaker.model import boom_names
from breaker.model.site import Site, default_site, load_site, site_names, sites_dir

BOOMS = list(boom_names())


def _base(path: Path) -> dict:
    with (sites_dir() / "x88_540r.toml").open("rb") as fh:
        return tomllib.load(fh)


def _write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "site.toml"
    p.write_text(text)
    return p


def test_shipped_sites_cover_shipped_booms() -> None:
    assert set(BOOMS) <= set(site_names())
    for name in BOOMS:
        assert default_site(name).boom == name


def test_default_site_unknown() -> None:
    with pytest.raises(UnknownName, match="nosuch"):
        default_site("nosuch")


@pytest.mark.parametrize("name", BOOMS)
def test_cells_numbered_row_then_column(name: str) -> None:
    site = default_site(name)
    nums = site.cell_numbers()
    assert len(nums) == 36 and nums[0] == 11 and nums[-1] == 66 and 35 in nums and 17 not in nums
    assert site.cell_center(35) == site.cell_center("35")


@pytest.mark.parametrize("name", BOOMS)
def test_cell_geometry(name: str) -> None:
    site = default_site(name)
    p = site.cell_pitch_m
    c11, c12, c21 = (np.array(site.cell_center(n)) for n in (11, 12, 21))
    # neighbours one pitch apart, columns 90 degrees left of rows
    assert np.linalg.norm(c12 - c11) == pytest.approx(p)
    assert np.linalg.norm(c21 - c11) == pytest.approx(p)
    row_dir = (c21 - c11) / p
    col_dir = (c12 - c11) / p
    assert row_dir[0] * col_dir[1] - row_dir[1] * col_dir[0] == pytest.approx(1.0)
    assert math.atan2(row_dir[1], row_dir[0]) == pytest.approx(site.grid_yaw_rad)
    # the centre of all cells is the grid centre; row 1 is the nearest to the slew axis
    centers = np.array([site.cell_center(n) for n in site.cell_numbers()])
    assert centers.mean(axis=0) == pytest.approx(site.grid_center_m)
    assert np.linalg.norm(site.cell_center(13)) < np.linalg.norm(site.cell_center(63))
    # the outline encloses every cell corner; area = (rows p) (columns p)
    out = site.outline()
    x, y = out[:, 0], out[:, 1]
    area = 0.5 * abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))
    assert area == pytest.approx(site.rows * site.columns * p * p)
    for n in site.cell_numbers():
        corners = site.cell_corners(n)
        assert corners.mean(axis=0) == pytest.approx(site.cell_center(n))
        assert site.cell_at(*site.cell_center(n)) == n


@pytest.mark.parametrize("bad", [0, 10, 17, 70, 101, -11, "ab", "1", 3.5, None, True])
def test_bad_cell_is_unknown_name(bad: object) -> None:
    site = default_site("x88_540r")
    with pytest.raises(UnknownName, match="cell"):
        site.cell_center(bad)  # type: ignore[arg-type]


@settings(max_examples=60, deadline=None)
@given(
    yaw=st.floats(-math.pi, math.pi),
    cx=st.floats(-5, 5),
    cy=st.floats(-5, 5),
    pitch=st.floats(0.2, 1.0),
    u=st.floats(-0.49, 0.49),
    v=st.floats(-0.49, 0.49),
    cell=st.sampled_from([11, 16, 23, 35, 44, 61, 66]),
)
def test_cell_at_inverts_cell_center_any_yaw(
    yaw: float, cx: float, cy: float, pitch: float, u: float, v: float, cell: int
) -> None:
    site = Site.from_mapping(
        {**_base(Path()), "grid": {"center_m": [cx, cy], "yaw_rad": yaw, "cell_pitch_m": pitch}}
    )
    x, y = site.cell_center(cell)
    c, s = math.cos(yaw), math.sin(yaw)
    # offset (u, v) pitches along (rows, columns) stays inside the cell
    px = x + pitch * (u * c - v * s)
    py = y + pitch * (u * s + v * c)
    assert site.cell_at(px, py) == cell
    # expected centre from the definition: centre + (r - 3.5) p row_dir + (c - 3.5) p col_dir
    r, k = divmod(cell, 10)
    ex = cx + (r - 3.5) * pitch * c - (k - 3.5) * pitch * s
    ey = cy + (r - 3.5) * pitch * s + (k - 3.5) * pitch * c
    assert (x, y) == pytest.approx((ex, ey), abs=1e-9)


def test_heights() -> None:
    site = default_site("x88_540r")
    assert site.rock_top_z_m == pytest.approx(site.grid_top_z_m + site.rock_top_height_m)
    assert site.travel_z_m == pytest.approx(site.rock_top_z_m + site.clearance_m)
    assert site.floor_z_m == pytest.approx(site.grid_top_z_m + site.floor_margin_m)
    t = site.cell_target(35)
    assert t[2] == site.travel_z_m and tuple(t[:2]) == site.cell_center(35)
    assert site.cell_target(35, 0.4)[2] == 0.4


@pytest.mark.parametrize("name", [n for n in BOOMS if breaker.load_boom(n).nq == 4])
def test_the_boom_can_push_the_sites_feed_force_over_every_cell(name: str) -> None:
    """The site's feed force breaks rock (at least the URDF's ``min_feed_force``) and the boom can
    push it at every reachable cell's rock top, vertical hammer: static equilibrium (virtual work) gives the
    joint torques ``G - J^T F`` for the rock's reaction ``F = (0, 0, F_feed)`` on the tool, the
    actuator forces ``f`` with ``J_c^T f`` equal to them (least squares over several actuators of a
    joint), each within the supply pressure's ``p_s A1 - p_t A2`` pushing and ``p_t A1 - p_s A2``
    pulling (the closed form of the chambers)."""
    from breaker.kinematics import VERTICAL_PITCH, ClosedFormIK

    boom = breaker.load_boom(name)
    site = default_site(name)
    h = boom.hydraulics
    assert site.feed_force_n >= h.hammer.min_feed_force, (site.feed_force_n, h.hammer.min_feed_force)
    push = h.supply_pressure * boom.area_1 - h.tank_pressure * boom.area_2
    pull = h.tank_pressure * boom.area_1 - h.supply_pressure * boom.area_2
    ik = ClosedFormIK(boom)
    force = np.array([0.0, 0.0, site.feed_force_n])
    reached = []
    for cell in site.cell_numbers():
        try:
            q = ik.solve(site.cell_target(cell, site.rock_top_z_m), VERTICAL_PITCH, 0.0)
        except UnreachableTarget:
            continue  # a corner cell out of a vertical hammer's reach
        reached.append(cell)
        st_ = boom.state(q)
        tau = st_.gravity - st_.J_task[:3].T @ force
        f = np.linalg.lstsq(st_.J_c.T, tau, rcond=None)[0]
        assert np.allclose(st_.J_c.T @ f, tau, rtol=1e-9, atol=1e-6 * float(np.max(np.abs(tau))))
        assert np.all(f <= push) and np.all(f >= pull), (cell, f, push, pull)
    assert {11, 15, 23, 31, 35} <= set(reached)  # the thesis' targets, the demo's


@pytest.mark.parametrize("name", BOOMS)
def test_poses_fit_the_boom(name: str) -> None:
    site = default_site(name)
    boom = breaker.load_boom(name)
    site.check_boom(boom)
    # standby: hammer vertical (thesis: phi = -pi), above the grid's near part, above travel height
    q = np.array(site.standby_q)
    assert boom.tool_pitch(q) == pytest.approx(-math.pi, abs=math.radians(0.1))
    axis = boom.tool_axis(q)
    assert axis @ np.array([0.0, 0.0, -1.0]) > math.cos(math.radians(0.1))
    tip = boom.tool_position(q)
    assert tip[2] >= site.travel_z_m
    cell = site.cell_at(tip[0], tip[1])
    assert cell is not None and cell // 10 <= 2
    # rest: folded, tool tip well above the grid top and off the grid
    rest_tip = boom.tool_position(np.array(site.rest_q))
    assert rest_tip[2] >= site.travel_z_m
    assert site.cell_at(rest_tip[0], rest_tip[1]) is None


def test_check_boom_rejects_wrong_poses() -> None:
    boom = breaker.load_boom("x88_540r")
    data = _base(Path())
    with pytest.raises(SiteError, match=r"poses.rest_rad.*4 angles"):
        Site.from_mapping({**data, "poses": {**data["poses"], "rest_rad": [0.0, 1.0]}}).check_boom(
            boom
        )
    with pytest.raises(SiteError, match=r"poses.standby_rad.*'lift'"):
        Site.from_mapping(
            {**data, "poses": {**data["poses"], "standby_rad": [0.0, 3.0, -1.0, -2.0]}}
        ).check_boom(boom)


@pytest.mark.parametrize(
    ("change", "key", "message"),
    [
        ({"grid": {"cell_pitch_m": -0.5}}, "grid.cell_pitch_m", "> 0"),
        ({"grid": {"cell_pitch_m": "wide"}}, "grid.cell_pitch_m", "number"),
        ({"grid": {"center_m": [1.0]}}, "grid.center_m", "two numbers"),
        ({"grid": {"rows": 12}}, "grid.rows", "1..9"),
        ({"grid": {"rows": 6.0}}, "grid.rows", "integer"),
        ({"grid": {"pitch": 0.5}}, "grid.pitch", "unknown key"),
        ({"rock": {"top_height_m": -0.1}}, "rock.top_height_m", ">= 0"),
        ({"hammer": {"feed_force_n": 0.0}}, "hammer.feed_force_n", "> 0"),
        ({"hammer": {"time_limit_s": float("nan")}}, "hammer.time_limit_s", "> 0"),
        ({"motion": {"floor_margin_m": 5.0}}, "motion.floor_margin_m", "below"),
        ({"poses": {"rest_rad": [0.0, "x"]}}, "poses.rest_rad", "number"),
        ({"poses": {"rest_rad": []}}, "poses.rest_rad", "non-empty"),
        ({"colour": "red"}, "colour", "unknown key"),
        ({"extras": {"a": 1}}, "extras", "unknown table"),
        ({"name": 3}, "name", "string"),
    ],
)
def test_bad_values_name_key_and_value(change: dict, key: str, message: str) -> None:
    data = _base(Path())
    for k, v in change.items():
        data[k] = {**data[k], **v} if isinstance(v, dict) and k in data else v
    with pytest.raises(SiteError, match=message) as info:
        Site.from_mapping(data, "x.toml")
    assert info.value.key == key
    assert key in str(info.value) and "x.toml" in str(info.value)
    assert isinstance(info.value, BreakerError)


def test_missing_key(tmp_path: Path) -> None:
    text = (sites_dir() / "x88_540r.toml").read_text().replace("cell_pitch_m", "# cell_pitch_m")
    with pytest.raises(SiteError, match=r"grid.cell_pitch_m.*required"):
        load_site(_write(tmp_path, text))


def test_file_errors(tmp_path: Path) -> None:
    with pytest.raises(SiteError, match="no such file"):
        load_site(tmp_path / "none.toml")
    with pytest.raises(SiteError, match="not valid TOML"):
        load_site(_write(tmp_path, "name = \n"))


def test_load_round_trip(tmp_path: Path) -> None:
    text = (sites_dir() / "mc_compact.toml").read_text()
    a = load_site(_write(tmp_path, text))
    b = default_site("mc_compact")
    assert a == b and a.path is not None
    with pytest.raises(AttributeError):
        a.cell_pitch_m = 1.0  # type: ignore[misc]


def _tool_pose_site(name: str, standby: str) -> str:
    text = (sites_dir() / f"{name}.toml").read_text()
    text = re.sub(r"^standby_rad = .*$", standby, text, flags=re.M)
    assert "standby_rad" not in text
    return text


@pytest.mark.parametrize("name", boom_names())
def test_standby_given_as_a_tool_position_is_converted_by_the_ik(name: str, tmp_path: Path) -> None:
    from breaker.kinematics.site_poses import resolve_poses

    boom = breaker.load_boom(name)
    shipped = default_site(name)
    p = boom.tool_position(np.array(shipped.standby_q))  # the shipped pose's tool tip (Pinocchio)
    path = tmp_path / "site.toml"
    path.write_text(_tool_pose_site(name, f"standby_tool_m = [{float(p[0])!r}, {float(p[1])!r}, {float(p[2])!r}]"))
    site = load_site(path)
    assert site.standby_q == () and site.standby_tool_m == pytest.approx(tuple(p))
    with pytest.raises(SiteError, match=r"poses\.standby_tool_m"):
        site.check_boom(boom)  # not converted yet: named, not a crash
    q = np.array(resolve_poses(site, boom).standby_q)
    assert boom.tool_position(q) == pytest.approx(p, abs=1e-6)
    assert boom.tool_pitch(q) == pytest.approx(-math.pi, abs=1e-6)  # vertical by default
    resolve_poses(site, boom).check_boom(boom)


def test_a_pose_given_both_ways_or_out_of_reach_is_named(tmp_path: Path) -> None:
    from breaker.kinematics.site_poses import resolve_poses

    path = tmp_path / "site.toml"
    text = (sites_dir() / "x88_540r.toml").read_text()
    path.write_text(text.replace("[poses]", "[poses]\nstandby_tool_m = [1.4, 0.0, 1.2]"))
    with pytest.raises(SiteError, match=r"either poses\.standby_rad or poses\.standby_tool_m"):
        load_site(path)
    path.write_text(_tool_pose_site("x88_540r", "standby_tool_m = [40.0, 0.0, 1.2]"))
    with pytest.raises(SiteError, match=r"poses.standby_tool_m.*unreachable for boom 'x88_540r'"):
        resolve_poses(load_site(path), breaker.load_boom("x88_540r"))


def test_the_sequence_takes_a_site_with_tool_positions(tmp_path: Path) -> None:
    from breaker.control.sequence import BreakingSequence

    boom, shipped = breaker.load_boom("x88_540r"), default_site("x88_540r")
    p = boom.tool_position(np.array(shipped.standby_q))
    path = tmp_path / "site.toml"
    path.write_text(_tool_pose_site("x88_540r", f"standby_tool_m = [{float(p[0])!r}, {float(p[1])!r}, {float(p[2])!r}]"))
    seq = BreakingSequence(boom, load_site(path))
    assert boom.tool_position(seq.standby_q) == pytest.approx(p, abs=1e-6)
    assert seq.site.standby_q == pytest.approx(shipped.standby_q, abs=1e-5)  # the same elbow-up branch
