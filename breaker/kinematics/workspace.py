"""The vertical-hammer workspace (thesis Fig. 2.3) and which grid cells it covers.

A point counts as reachable if some joint configuration inside the joint *and* stroke limits
puts the tool tip there with the hammer vertical. For booms of the thesis' structure the test
is the closed-form IK (exact); for other booms it is the QP IK iterated to convergence.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from breaker.errors import InvalidParameter, ModelError
from breaker.kinematics.closed_form import VERTICAL_PITCH, ClosedFormIK
from breaker.model import Boom
from breaker.model.site import Site


def vertical_reach_test(boom: Boom) -> Callable[[np.ndarray], bool]:
    """A function telling whether a tool tip position (m) is reachable with the hammer vertical.

    Closed form for booms of the thesis' structure, else the QP IK: points beyond the tool's
    reach from the first joint (triangle inequality) are out at once; others are solved from
    the last configuration that reached (a scan's neighbour), then a few fixed seeds.
    """
    try:
        ik = ClosedFormIK(boom)
    except ModelError:
        from breaker.kinematics.limits.floor_limit import tool_reach
        from breaker.kinematics.qp_ik import QpIK

        qp = QpIK.vertical(boom)
        seeds = [
            boom.neutral(),
            0.25 * (3 * boom.q_lower + boom.q_upper),
            0.25 * (boom.q_lower + 3 * boom.q_upper),
        ]
        first = boom.model.jointPlacements[1].translation.copy()
        reach = tool_reach(boom)
        last: list[np.ndarray] = []

        def by_qp(p: np.ndarray) -> bool:
            if float(np.linalg.norm(p - first)) > reach:
                return False
            for s in (*last, *seeds):
                res = qp.solve(p, s, tolerance=1e-3)
                if res.reached:
                    last[:] = [res.q]
                    return True
            return False

        return by_qp
    return lambda p: ik.is_reachable(p, VERTICAL_PITCH)


@dataclass(frozen=True)
class VerticalWorkspace:
    """The reachable region in the boom's vertical plane with the hammer vertical.

    Attributes:
        boom: The boom's name.
        azimuth: Azimuth of the plane it was computed in (rad).
        r: Radial coordinates from the slew axis (m), shape (nr,).
        z: Heights (m), shape (nz,).
        reachable: Mask, shape (nz, nr): True where the point is reachable.
    """

    boom: str
    azimuth: float
    r: np.ndarray
    z: np.ndarray
    reachable: np.ndarray

    def radial_range(self, z: float) -> tuple[float, float] | None:
        """The reachable radial interval (m) at the height nearest ``z``, or None."""
        i = int(np.argmin(np.abs(self.z - z)))
        row = self.r[self.reachable[i]]
        return None if row.size == 0 else (float(row.min()), float(row.max()))

    @property
    def area(self) -> float:
        """Area of the reachable region (m^2)."""
        dr = float(self.r[1] - self.r[0]) if self.r.size > 1 else 0.0
        dz = float(self.z[1] - self.z[0]) if self.z.size > 1 else 0.0
        return float(self.reachable.sum()) * dr * dz


def vertical_workspace(
    boom: Boom,
    resolution: float = 0.02,
    r_range: tuple[float, float] | None = None,
    z_range: tuple[float, float] | None = None,
    azimuth: float | None = None,
) -> VerticalWorkspace:
    """Sample the vertical-hammer workspace on a grid in the boom's plane.

    Args:
        boom: The boom.
        resolution: Grid spacing (m).
        r_range: Radial extent (m); by default that of the tool tip over the joint ranges.
        z_range: Height extent (m); by default that of the tool tip over the joint ranges.
        azimuth: Plane azimuth (rad); by default that of the mid slew angle.

    Raises:
        InvalidParameter: ``resolution`` is not positive.
    """
    if not resolution > 0.0:
        raise InvalidParameter("resolution", resolution, "a grid spacing > 0 (m)")
    if azimuth is None:
        p = boom.tool_position(boom.neutral())
        azimuth = math.atan2(float(p[1]), float(p[0]))
    if r_range is None or z_range is None:
        # extent of the tool tip over the joint box (any pitch): a bound on the vertical region
        rng = np.random.default_rng(0)
        tips = np.array(
            [boom.tool_position(q) for q in rng.uniform(boom.q_lower, boom.q_upper, (400, boom.nq))]
        )
        rad = np.hypot(tips[:, 0], tips[:, 1])
        pad = 0.1
        r_range = r_range or (0.0, float(rad.max()) + pad)
        z_range = z_range or (float(tips[:, 2].min()) - pad, float(tips[:, 2].max()) + pad)
    r0, r1 = r_range
    z0, z1 = z_range
    r = np.arange(r0, r1 + 0.5 * resolution, resolution)
    z = np.arange(z0, z1 + 0.5 * resolution, resolution)
    test = vertical_reach_test(boom)
    ca, sa = math.cos(azimuth), math.sin(azimuth)
    mask = np.zeros((z.size, r.size), dtype=bool)
    for i, zi in enumerate(z):
        for j, rj in enumerate(r):
            mask[i, j] = test(np.array([rj * ca, rj * sa, zi]))
    return VerticalWorkspace(boom.name, azimuth, r, z, mask)


@dataclass(frozen=True)
class CellReach:
    """Whether one grid cell can be worked with the hammer vertical.

    Attributes:
        number: Cell number (row digit, column digit).
        center: Cell centre (x, y) in the base frame (m).
        radius: Distance of the centre from the slew axis (m).
        z_range: Lowest and highest reachable tool tip Z over the centre (m), or None.
        at_floor: Reachable at the floor height (grid top + margin).
        at_rock_top: Reachable at the rock-top height (where contact is expected).
        at_travel: Reachable at the travel height (rock top + clearance).
    """

    number: int
    center: tuple[float, float]
    radius: float
    z_range: tuple[float, float] | None
    at_floor: bool
    at_rock_top: bool
    at_travel: bool

    @property
    def reachable(self) -> bool:
        """True if the rock-breaking sequence can work this cell (rock top and travel height)."""
        return self.at_rock_top and self.at_travel


def cell_reachability(
    boom: Boom, site: Site, dz: float = 0.02, z_span: tuple[float, float] = (0.0, 4.0)
) -> tuple[CellReach, ...]:
    """Vertical reachability of every cell centre of ``site`` for ``boom``.

    Args:
        boom: The boom.
        site: The site.
        dz: Height step of the scan for the reachable Z range (m).
        z_span: Heights scanned, relative to the grid top (m).
    """
    test = vertical_reach_test(boom)
    heights = np.arange(site.grid_top_z_m + z_span[0], site.grid_top_z_m + z_span[1] + 0.5 * dz, dz)
    out = []
    for n in site.cell_numbers():
        x, y = site.cell_center(n)
        ok = [test(np.array([x, y, z])) for z in heights]
        zs = heights[np.array(ok, dtype=bool)]
        z_range = None if zs.size == 0 else (float(zs.min()), float(zs.max()))

        def at(z: float, x: float = x, y: float = y) -> bool:
            return test(np.array([x, y, z]))

        out.append(
            CellReach(
                n,
                (x, y),
                math.hypot(x, y),
                z_range,
                at(site.floor_z_m),
                at(site.rock_top_z_m),
                at(site.travel_z_m),
            )
        )
    return tuple(out)


def format_cell_table(site: Site, cells: Sequence[CellReach]) -> str:
    """The grid as a table (rows outward, columns left to right) and a per-cell list.

    Marks: ``OK`` reachable at rock top and travel height (``OK+`` also down to the floor),
    ``t`` at travel height only, ``r`` at rock top only, ``--`` not reachable.
    """
    by = {c.number: c for c in cells}
    lines = [
        f"site {site.name!r} for boom {site.boom!r}: grid top Z {site.grid_top_z_m:.3f} m, "
        f"floor {site.floor_z_m:.3f} m, rock top {site.rock_top_z_m:.3f} m, travel {site.travel_z_m:.3f} m",
        "reachable with the hammer vertical, inside joint and stroke limits:",
        "row\\col " + "".join(f"{c:>6d}" for c in range(1, site.columns + 1)),
    ]

    def mark(c: CellReach) -> str:
        if c.reachable:
            return "OK+" if c.at_floor else "OK"
        if c.at_travel:
            return "t"
        if c.at_rock_top:
            return "r"
        return "--"

    for r in range(site.rows, 0, -1):
        lines.append(
            f"{r:>7d} " + "".join(f"{mark(by[10 * r + k]):>6s}" for k in range(1, site.columns + 1))
        )
    lines.append(
        "(row 1 nearest the boom; OK+ = also down to the floor, t = travel height only, r = rock top only)"
    )
    lines.append("")
    lines.append(
        f"{'cell':>4}  {'x':>7} {'y':>7} {'radius':>7}   {'reachable Z range':>20}  floor rock travel"
    )
    for c in cells:
        zr = "none" if c.z_range is None else f"{c.z_range[0]:.2f} .. {c.z_range[1]:.2f} m"
        yes = {True: "yes", False: "no"}
        lines.append(
            f"{c.number:>4}  {c.center[0]:7.3f} {c.center[1]:7.3f} {c.radius:7.3f}   {zr:>20}  "
            f"{yes[c.at_floor]:>5} {yes[c.at_rock_top]:>4} {yes[c.at_travel]:>6}"
        )
    n_ok = sum(c.reachable for c in cells)
    lines.append(f"{n_ok} of {len(cells)} cells reachable at rock top and travel height")
    return "\n".join(lines)


def plot_workspace(
    workspace: VerticalWorkspace,
    site: Site | None,
    cells: Sequence[CellReach] | None,
    path: str | Path,
) -> None:
    """Draw the region (side view) and the grid cells (top view) into an image file.

    Args:
        workspace: The sampled region.
        site: The site to draw, if any.
        cells: Its reachability, if computed.
        path: Output file (``.png``, ``.svg``, ``.pdf``).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Polygon

    fig, (ax_side, ax_top) = plt.subplots(1, 2, figsize=(13, 5.5))
    ws = workspace
    ax_side.contourf(ws.r, ws.z, ws.reachable.astype(float), levels=[0.5, 1.5], colors=["#9ecae1"])
    ax_side.contour(
        ws.r, ws.z, ws.reachable.astype(float), levels=[0.5], colors=["#08519c"], linewidths=1.0
    )
    ax_side.set_title(f"{ws.boom}: tool tip reachable with the hammer vertical")
    ax_side.set_xlabel("radius from slew axis r (m)")
    ax_side.set_ylabel("height Z (m)")
    ax_side.set_aspect("equal")
    ax_side.grid(True, alpha=0.3)
    if ws.reachable.any():
        zi, ri = np.nonzero(ws.reachable)
        ax_side.set_xlim(0.0, float(ws.r[ri.max()]) + 0.5)
        ax_side.set_ylim(float(ws.z[zi.min()]) - 0.5, float(ws.z[zi.max()]) + 0.5)
    if site is not None:
        radii = np.hypot(site.outline()[:, 0], site.outline()[:, 1])
        centers = np.array([site.cell_center(n) for n in site.cell_numbers()])
        rc = np.hypot(centers[:, 0], centers[:, 1])
        r_lo = float(min(radii.min(), rc.min() - 0.5 * site.cell_pitch_m))
        r_hi = float(max(radii.max(), rc.max()))
        ax_side.plot(
            [r_lo, r_hi], [site.grid_top_z_m] * 2, color="k", linewidth=3, label="grid top"
        )
        for z, name, style in (
            (site.floor_z_m, "floor", ":"),
            (site.rock_top_z_m, "rock top", "--"),
            (site.travel_z_m, "travel height", "-."),
        ):
            ax_side.axhline(z, color="0.4", linestyle=style, linewidth=1, label=f"{name} {z:.2f} m")
        ax_side.legend(loc="lower left", fontsize=8)
        by = {c.number: c for c in cells} if cells is not None else {}
        for n in site.cell_numbers():
            c = by.get(n)
            color = (
                "#bdbdbd"
                if c is None
                else (
                    "#74c476"
                    if c.reachable
                    else ("#fdae6b" if c.at_travel or c.at_rock_top else "#fb6a4a")
                )
            )
            ax_top.add_patch(
                Polygon(
                    site.cell_corners(n), closed=True, facecolor=color, edgecolor="k", linewidth=0.8
                )
            )
            x, y = site.cell_center(n)
            ax_top.text(x, y, str(n), ha="center", va="center", fontsize=8)
        t = np.linspace(-math.pi, math.pi, 361)
        for z, style in ((site.rock_top_z_m, "--"), (site.travel_z_m, "-.")):
            rr = ws.radial_range(z)
            if rr is not None:
                for rad in rr:
                    ax_top.plot(
                        rad * np.cos(t),
                        rad * np.sin(t),
                        color="#08519c",
                        linestyle=style,
                        linewidth=0.8,
                    )
        ax_top.plot([0], [0], marker="+", color="k", markersize=12)
        out = site.outline()
        pad = site.cell_pitch_m
        ax_top.set_xlim(min(0.0, out[:, 0].min()) - pad, out[:, 0].max() + pad)
        ax_top.set_ylim(out[:, 1].min() - pad, out[:, 1].max() + pad)
        ax_top.set_title("grid, top view: green reachable, orange partly, red not")
    ax_top.set_aspect("equal")
    ax_top.set_xlabel("x (m)")
    ax_top.set_ylabel("y (m)")
    ax_top.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(str(path), dpi=110)
    plt.close(fig)
