"""Vertical-hammer workspace and grid reachability, checked against brute-force FK sampling."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import breaker
from breaker.cli import main
from breaker.kinematics import ClosedFormIK, QpIK
from breaker.kinematics.workspace import (
    cell_reachability,
    format_cell_table,
    plot_workspace,
    vertical_workspace,
)
from breaker.model import Boom, boom_names, default_site
from tests.conftest import Xml

BOOMS = list(boom_names())
_BOOMS: dict[str, Boom] = {}
_CELLS: dict[str, tuple] = {}


def boom(name: str) -> Boom:
    if name not in _BOOMS:
        _BOOMS[name] = breaker.load_boom(name)
    return _BOOMS[name]


def cells(name: str) -> tuple:
    if name not in _CELLS:
        # a boom without the closed form scans by the QP IK: a coarser height step
        _CELLS[name] = cell_reachability(boom(name), default_site(name), dz=0.02 if boom(name).nq == 4 else 0.25)
    return _CELLS[name]


def _vertical_samples(b: Boom, n: int = 200) -> np.ndarray:
    """(r, z) of vertical-hammer tool tips over a grid of lift and tilt angles, with the
    breaker angle closing phi = -pi (thesis Eq. 2.4), inside all joint and stroke limits;
    positions from Pinocchio."""
    out = []
    phi0 = Xml(b.name).dh()["phi0"]  # 0 in the DH layout
    for q2 in np.linspace(b.q_lower[1], b.q_upper[1], n):
        for q3 in np.linspace(b.q_lower[2], b.q_upper[2], n):
            q4 = -math.pi - phi0 - q2 - q3
            if not b.q_lower[3] <= q4 <= b.q_upper[3]:
                continue
            q = np.r_[0.0, q2, q3, q4, np.zeros(b.nq - 4)]  # a side-tilt hangs the hammer at 0
            c = b.strokes(q)
            if np.any(c < b.c_lower) or np.any(c > b.c_upper):
                continue
            p = b.tool_position(q)
            out.append((math.hypot(p[0], p[1]), p[2]))
    return np.array(out)


@pytest.mark.parametrize("name", BOOMS)
def test_region_matches_brute_force_sampling(name: str) -> None:
    b = boom(name)
    pts = _vertical_samples(b)
    if b.nq != 4:  # the QP IK scans: the four heights only, on rows of their own
        for z in (0.0, 0.3, 0.8, 1.2):
            band = pts[np.abs(pts[:, 1] - z) < 0.01]
            rr = vertical_workspace(b, resolution=0.05, azimuth=0.0, z_range=(z, z)).radial_range(z)
            assert rr is not None and band.size
            assert rr[0] == pytest.approx(band[:, 0].min(), abs=0.08)
            assert rr[1] == pytest.approx(band[:, 0].max(), abs=0.08)
        return
    ws = vertical_workspace(b, resolution=0.05, azimuth=0.0)
    for z in (0.0, 0.3, 0.8, 1.2):
        band = pts[np.abs(pts[:, 1] - z) < 0.01]
        rr = ws.radial_range(z)
        assert rr is not None and band.size
        # the sampled region fills the grid's range to within a grid step (+ sampling gaps)
        assert rr[0] == pytest.approx(band[:, 0].min(), abs=0.08)
        assert rr[1] == pytest.approx(band[:, 0].max(), abs=0.08)
    # every brute-force point is inside (or next to) the reachable mask
    ir = np.clip(np.round((pts[:, 0] - ws.r[0]) / 0.05).astype(int), 0, ws.r.size - 1)
    iz = np.clip(np.round((pts[:, 1] - ws.z[0]) / 0.05).astype(int), 0, ws.z.size - 1)
    near = ws.reachable[iz, ir]
    for dz in (-1, 1):
        near |= ws.reachable[np.clip(iz + dz, 0, ws.z.size - 1), ir]
    for dr in (-1, 1):
        near |= ws.reachable[iz, np.clip(ir + dr, 0, ws.r.size - 1)]
    assert near.mean() > 0.999
    assert ws.area > 1.0


def test_reference_site_thesis_cells_reachable() -> None:
    table = {c.number: c for c in cells("x88_540r")}
    for n in (11, 35, 15, 31, 23):
        assert table[n].reachable, table[n]
    assert sum(c.reachable for c in table.values()) >= 30  # most cells


@pytest.mark.parametrize("name", BOOMS)
def test_reported_cells_are_true(name: str) -> None:
    """Reachable cells: a vertical pose inside the limits exists (checked with Pinocchio).
    Unreachable ones: the QP IK cannot reach them either, from several starts."""
    b = boom(name)
    site = default_site(name)
    cf = ClosedFormIK(b) if b.nq == 4 else None
    qp = QpIK.vertical(b)
    for c in cells(name):
        for z, ok in ((site.rock_top_z_m, c.at_rock_top), (site.travel_z_m, c.at_travel)):
            target = site.cell_target(c.number, z)
            if ok:
                q = cf.solve(target) if cf else qp.solve(target, np.array(site.standby_q), tolerance=1e-10).q
                # the closed form is exact; the QP IK (five-joint booms) converges to about 0.1 um
                assert b.tool_position(q) == pytest.approx(target, abs=1e-9 if cf else 1e-6)
                assert -b.tool_axis(q)[2] > math.cos(math.radians(0.1))
                b.check_joint_limits(q, tol=1e-9)
                b.check_stroke_limits(b.strokes(q), tol=1e-9)
            else:
                for q0 in (np.array(site.standby_q), b.neutral()):
                    res = qp.solve(target, q0, max_iterations=120)
                    assert not res.reached, (c.number, z)


def test_table_text() -> None:
    site = default_site("x88_540r")
    text = format_cell_table(site, cells("x88_540r"))
    for n in site.cell_numbers():
        assert f"\n  {n}  " in text
    assert "cells reachable" in text


def test_plot_and_cli(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    b = boom("mc_compact")
    site = default_site("mc_compact")
    ws = vertical_workspace(b, resolution=0.1)
    out = tmp_path / "ws.png"
    plot_workspace(ws, site, cells("mc_compact"), out)
    assert out.stat().st_size > 10_000
    png = tmp_path / "cli.png"
    assert (
        main(["workspace", "--boom", "mc_compact", "--plot", str(png), "--resolution", "0.1"]) == 0
    )
    assert png.stat().st_size > 10_000
    assert "cells reachable" in capsys.readouterr().out


def test_cli_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["workspace", "--site", str(tmp_path / "none.toml")]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no such file" in err[0]
    bad = tmp_path / "bad.toml"
    bad.write_text(
        (Path(breaker.model.site.sites_dir()) / "x88_540r.toml")
        .read_text()
        .replace("0.5 ", "-0.5 ", 1)
    )
    assert main(["workspace", "--site", str(bad)]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "grid.cell_pitch_m" in err[0]
