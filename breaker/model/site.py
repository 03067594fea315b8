"""The site: the grizzly grid beside a boom, its cells, and the poses and settings of the sequence.

A site is a TOML file (``sites/<boom>.toml`` ships one per boom). Positions are in the boom's
base frame (m, Z up, the slew axis through the origin), angles in rad. The grid has
``rows x columns`` cells numbered row digit then column digit (thesis Fig. 4.2): cell ``35`` is
row 3, column 5. Rows count from the boom outwards along the grid's row direction (``yaw_rad``
from base +x about +Z); columns count along the row direction turned +90 degrees.

Example file::

    name = "x88_540r"
    boom = "x88_540r"
    [grid]
    center_m = [2.25, 0.0]
    yaw_rad = 0.0
    cell_pitch_m = 0.5
    rows = 6
    columns = 6
    top_z_m = 0.0
    bar_width_m = 0.06        # optional: the openings (needed by the depth sensor)
    [rock]
    top_height_m = 0.3
    [sensor]                  # optional: a depth sensor (every key, or no table)
    position_m = [2.25, 2.4, 4.0]
    look_at_m = [2.25, 0.0, 0.0]
    fov_rad = [0.8, 0.8]
    resolution = [200, 160]
    rate_hz = 5.0
    range_noise_m = 0.005
    dropout_probability = 0.02
    max_range_m = 12.0
    [motion]
    clearance_m = 0.5
    floor_margin_m = 0.05
    approach_speed_m_s = 0.05
    travel_speed_m_s = 0.3
    [hammer]
    feed_force_n = 35000.0
    time_limit_s = 30.0
    [poses]
    rest_rad = [1.5708, 1.70, -2.30, -1.70]
    standby_rad = [0.0, 1.59656, -1.755902, -2.982251]
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from breaker.errors import SiteError, UnknownName
from breaker.model.site_file import KEY_OF as _KEY_OF
from breaker.model.site_file import LAYOUT as _LAYOUT
from breaker.model.site_file import POSE_KEYS as _POSE_KEYS
from breaker.model.site_file import read_toml, site_fields

if TYPE_CHECKING:
    from breaker.model import Boom


@dataclass(frozen=True)
class Site:
    """A grizzly grid beside a boom and the settings of the rock-breaking sequence.

    Attributes:
        name: Site name.
        boom: Name of the boom this site is laid out for.
        grid_center_m: Grid centre (x, y) in the base frame (m).
        grid_yaw_rad: Direction of increasing row number, from base +x about +Z (rad).
        cell_pitch_m: Centre-to-centre distance of neighbouring cells (m).
        rows: Number of rows (1..9).
        columns: Number of columns (1..9).
        grid_top_z_m: Z of the grid top in the base frame (m).
        rock_top_height_m: Expected rock top above the grid top (m).
        clearance_m: Height of the tool tip above the rock top when moving over a cell (m).
        floor_margin_m: The tool tip is never commanded below grid top + this margin (m), except
            in a contact approach.
        rest_q: Rest (parked, folded) joint positions (rad); empty when given as a tool
            position, until :func:`breaker.kinematics.site_poses.resolve_poses` fills it.
        standby_q: Standby joint positions, hammer vertical, beside the grid (rad); likewise.
        feed_force_n: Downward feed force while hammering (N, positive).
        hammer_time_limit_s: Give up hammering a rock after this long (s).
        approach_speed_m_s: Tool speed of the approach toward the rock (m/s).
        travel_speed_m_s: Tool speed of moves between cells and standby (m/s).
        rest_tool_m: Rest as a tool tip position (x, y, z) in the base frame (m), or None.
        standby_tool_m: Standby as a tool tip position (m), or None.
        rest_pitch_rad: Tool pitch at rest when given as a position (rad; -pi is vertical).
        standby_pitch_rad: Tool pitch at standby when given as a position (rad).
        grid_bar_width_m: Width of the grid's bars (m), or None when not given; a cell's
            opening is ``cell_pitch_m - grid_bar_width_m``.
        sensor_position_m: Depth sensor's optical centre (x, y, z), base frame (m); the
            optional ``[sensor]`` table (all its keys are then required, see
            :mod:`breaker.plants.sim.depth_sensor`), or None.
        sensor_look_at_m: Point the sensor's optical axis passes through (m).
        sensor_fov_rad: Field of view (horizontal, vertical) (rad), each in (0, pi).
        sensor_resolution: Rays (horizontal, vertical), each >= 2.
        sensor_rate_hz: Scans per second (Hz).
        sensor_range_noise_m: Standard deviation of the range noise (m).
        sensor_dropout_probability: Probability a ray returns nothing, in [0, 1).
        sensor_max_range_m: Longest range that returns (m).
        path: The file it was loaded from, when known.
    """

    name: str
    boom: str
    grid_center_m: tuple[float, float]
    cell_pitch_m: float
    rock_top_height_m: float
    clearance_m: float
    floor_margin_m: float
    rest_q: tuple[float, ...]
    standby_q: tuple[float, ...]
    feed_force_n: float
    hammer_time_limit_s: float
    grid_yaw_rad: float = 0.0
    rows: int = 6
    columns: int = 6
    grid_top_z_m: float = 0.0
    approach_speed_m_s: float = 0.05
    travel_speed_m_s: float = 0.3
    rest_tool_m: tuple[float, float, float] | None = None
    standby_tool_m: tuple[float, float, float] | None = None
    rest_pitch_rad: float = -math.pi
    standby_pitch_rad: float = -math.pi
    grid_bar_width_m: float | None = None
    sensor_position_m: tuple[float, float, float] | None = None
    sensor_look_at_m: tuple[float, float, float] | None = None
    sensor_fov_rad: tuple[float, float] | None = None
    sensor_resolution: tuple[int, int] | None = None
    sensor_rate_hz: float | None = None
    sensor_range_noise_m: float | None = None
    sensor_dropout_probability: float | None = None
    sensor_max_range_m: float | None = None
    path: str | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        def bad(fld: str, reason: str) -> SiteError:
            return SiteError(_KEY_OF[fld], getattr(self, fld), reason, self.path)

        for fld in ("name", "boom"):
            if not isinstance(getattr(self, fld), str) or not getattr(self, fld):
                raise bad(fld, "must be a non-empty string")
        for fld in ("rows", "columns"):
            v = getattr(self, fld)
            if isinstance(v, bool) or not isinstance(v, int) or not 1 <= v <= 9:
                raise bad(
                    fld, "must be an integer in 1..9 (cells are numbered row digit, column digit)"
                )
        if len(self.grid_center_m) != 2 or not all(math.isfinite(v) for v in self.grid_center_m):
            raise bad("grid_center_m", "must be two finite numbers [x, y] (m)")
        positive = (
            "cell_pitch_m",
            "clearance_m",
            "feed_force_n",
            "hammer_time_limit_s",
            "approach_speed_m_s",
            "travel_speed_m_s",
        )
        for fld in positive:
            v = getattr(self, fld)
            if not (math.isfinite(v) and v > 0.0):
                raise bad(fld, "must be a finite number > 0")
        for fld in ("rock_top_height_m", "floor_margin_m"):
            v = getattr(self, fld)
            if not (math.isfinite(v) and v >= 0.0):
                raise bad(fld, "must be a finite number >= 0")
        for fld in ("grid_yaw_rad", "grid_top_z_m"):
            if not math.isfinite(getattr(self, fld)):
                raise bad(fld, "must be a finite number")
        if self.floor_margin_m >= self.rock_top_height_m + self.clearance_m:
            raise bad("floor_margin_m", "must be below the rock top height plus the clearance")
        for fld, tool in _POSE_KEYS.items():
            v, t = getattr(self, fld), getattr(self, tool)
            if t is not None:
                if len(t) != 3 or not all(math.isfinite(x) for x in t):
                    raise bad(tool, "must be three finite numbers [x, y, z] (m)")
                if not all(math.isfinite(x) for x in v):  # the IK's angles, once converted
                    raise bad(fld, "must be finite joint angles (rad)")
                continue
            if len(v) == 0 or not all(math.isfinite(x) for x in v):
                raise bad(fld, f"must be a non-empty list of finite joint angles (rad), or give {_KEY_OF[tool]}")
        for fld in ("rest_pitch_rad", "standby_pitch_rad"):
            if not math.isfinite(getattr(self, fld)):
                raise bad(fld, "must be a finite number")
        w = self.grid_bar_width_m
        if w is not None and not (math.isfinite(w) and 0.0 < w < self.cell_pitch_m):
            raise bad("grid_bar_width_m", f"must be a finite number in (0, cell_pitch_m = {self.cell_pitch_m:g})")
        self._check_sensor(bad)

    def _check_sensor(self, bad: Any) -> None:
        """The optional ``[sensor]`` table: all of its keys or none, each in range."""
        fields = [fld for fld, _ in _LAYOUT["sensor"].values()]
        given = [fld for fld in fields if getattr(self, fld) is not None]
        if not given:
            return
        for fld in fields:
            if getattr(self, fld) is None:
                raise bad(fld, "is required when the [sensor] table is given")
        pos, at = np.asarray(self.sensor_position_m), np.asarray(self.sensor_look_at_m)
        if not np.all(np.isfinite(pos)):
            raise bad("sensor_position_m", "must be three finite numbers [x, y, z] (m)")
        if not np.all(np.isfinite(at)) or np.linalg.norm(at - pos) < 1e-6:
            raise bad("sensor_look_at_m", "must be three finite numbers away from sensor.position_m (m)")
        fov = self.sensor_fov_rad or ()
        if not all(0.0 < f < math.pi for f in fov):
            raise bad("sensor_fov_rad", "must be two angles [horizontal, vertical] in (0, pi) (rad)")
        res = self.sensor_resolution or ()
        if not all(2 <= r <= 4096 for r in res):
            raise bad("sensor_resolution", "must be two integers [horizontal, vertical] in 2..4096")
        checks = (
            ("sensor_rate_hz", 0.0, math.inf, "a rate > 0 (Hz)"),
            ("sensor_max_range_m", 0.0, math.inf, "a range > 0 (m)"),
        )
        for fld, lo, hi, what in checks:
            v = getattr(self, fld)
            if not (math.isfinite(v) and lo < v < hi):
                raise bad(fld, f"must be {what}")
        noise = float(self.sensor_range_noise_m or 0.0)
        if not (math.isfinite(noise) and noise >= 0.0):
            raise bad("sensor_range_noise_m", "must be a finite number >= 0 (m)")
        if not (0.0 <= float(self.sensor_dropout_probability or 0.0) < 1.0):
            raise bad("sensor_dropout_probability", "must be a probability in [0, 1)")

    @property
    def has_sensor(self) -> bool:
        """Whether the site places a depth sensor (the ``[sensor]`` table)."""
        return self.sensor_position_m is not None

    @property
    def opening_m(self) -> float:
        """Clear width of a cell's opening, ``cell_pitch_m - grid_bar_width_m`` (m).

        Raises:
            SiteError: The site gives no ``grid.bar_width_m``.
        """
        if self.grid_bar_width_m is None:
            raise SiteError("grid.bar_width_m", None, "is required for the grid's openings", self.path)
        return self.cell_pitch_m - self.grid_bar_width_m

    # ------------------------------------------------------------------ loading
    @classmethod
    def from_toml(cls, path: str | Path) -> Site:
        """Load a site from a TOML file.

        Raises:
            SiteError: The file is missing, not TOML, or a key is missing, unknown or invalid.
        """
        return cls.from_mapping(read_toml(path), str(path))

    @classmethod
    def from_mapping(cls, data: Mapping[str, Any], path: str | None = None) -> Site:
        """Build a site from parsed TOML (nested tables as in the module docstring).

        Raises:
            SiteError: A key is missing, unknown, of the wrong type or out of range.
        """
        return cls(**site_fields(data, path), path=path)

    # ------------------------------------------------------------------ heights
    @property
    def rock_top_z_m(self) -> float:
        """Z of the expected rock top (m)."""
        return self.grid_top_z_m + self.rock_top_height_m

    @property
    def travel_z_m(self) -> float:
        """Z of the tool tip when moving above a cell: rock top plus clearance (m)."""
        return self.rock_top_z_m + self.clearance_m

    @property
    def floor_z_m(self) -> float:
        """Lowest Z the tool tip may be commanded to outside a contact approach (m)."""
        return self.grid_top_z_m + self.floor_margin_m

    # ------------------------------------------------------------------ cells
    def cell_numbers(self) -> tuple[int, ...]:
        """All cell numbers, row by row: 11, 12, ..., 66 for a 6 x 6 grid."""
        return tuple(
            10 * r + c for r in range(1, self.rows + 1) for c in range(1, self.columns + 1)
        )

    def _row_col(self, number: int | str) -> tuple[int, int]:
        try:
            n = int(number)
        except (TypeError, ValueError):
            n = -1
        r, c = divmod(n, 10)
        if isinstance(number, bool) or not (1 <= r <= self.rows and 1 <= c <= self.columns):
            raise UnknownName("cell", str(number), [str(k) for k in self.cell_numbers()])
        return r, c

    def _axes(self) -> tuple[np.ndarray, np.ndarray]:
        cy, sy = math.cos(self.grid_yaw_rad), math.sin(self.grid_yaw_rad)
        return np.array([cy, sy]), np.array([-sy, cy])

    def _grid_point(self, u: float, v: float) -> tuple[float, float]:
        """Base-frame (x, y) of grid offsets u (along rows), v (along columns) from the centre."""
        row_dir, col_dir = self._axes()
        p = np.asarray(self.grid_center_m) + u * row_dir + v * col_dir
        return float(p[0]), float(p[1])

    def cell_center(self, number: int | str) -> tuple[float, float]:
        """Centre (x, y) of a cell in the base frame (m).

        Args:
            number: Cell number, row digit then column digit (``35`` or ``"35"``).

        Raises:
            UnknownName: No such cell; the message lists the valid numbers.
        """
        r, c = self._row_col(number)
        p = self.cell_pitch_m
        return self._grid_point((r - 0.5 * (self.rows + 1)) * p, (c - 0.5 * (self.columns + 1)) * p)

    def cell_target(self, number: int | str, height_m: float | None = None) -> np.ndarray:
        """Tool tip target (x, y, z) over a cell (m); z defaults to the travel height.

        Args:
            number: Cell number.
            height_m: Z of the target in the base frame (m).

        Raises:
            UnknownName: No such cell.
        """
        x, y = self.cell_center(number)
        return np.array([x, y, self.travel_z_m if height_m is None else float(height_m)])

    def cell_corners(self, number: int | str) -> np.ndarray:
        """The four corners (x, y) of a cell, counter-clockwise, shape (4, 2) (m).

        Raises:
            UnknownName: No such cell.
        """
        r, c = self._row_col(number)
        p = self.cell_pitch_m
        u0 = (r - 1 - 0.5 * self.rows) * p
        v0 = (c - 1 - 0.5 * self.columns) * p
        return np.array(
            [self._grid_point(u0 + du, v0 + dv) for du, dv in ((0, 0), (p, 0), (p, p), (0, p))]
        )

    def outline(self) -> np.ndarray:
        """The grid's outer corners (x, y), counter-clockwise, shape (4, 2) (m)."""
        hu, hv = 0.5 * self.rows * self.cell_pitch_m, 0.5 * self.columns * self.cell_pitch_m
        return np.array(
            [self._grid_point(u, v) for u, v in ((-hu, -hv), (hu, -hv), (hu, hv), (-hu, hv))]
        )

    def cell_at(self, x: float, y: float) -> int | None:
        """The number of the cell containing base-frame point (x, y), or None off the grid."""
        row_dir, col_dir = self._axes()
        d = np.array([x, y]) - np.asarray(self.grid_center_m)
        r = math.floor(float(d @ row_dir) / self.cell_pitch_m + 0.5 * self.rows) + 1
        c = math.floor(float(d @ col_dir) / self.cell_pitch_m + 0.5 * self.columns) + 1
        if 1 <= r <= self.rows and 1 <= c <= self.columns:
            return 10 * r + c
        return None

    # ------------------------------------------------------------------ against a boom
    def check_boom(self, boom: Boom) -> None:
        """Check the poses fit ``boom``: one angle per joint, inside the joint limits.

        Raises:
            SiteError: A pose has the wrong length or breaks a joint limit.
        """
        for fld in ("rest_q", "standby_q"):
            q = np.asarray(getattr(self, fld))
            if q.size == 0 and getattr(self, _POSE_KEYS[fld]) is not None:
                raise SiteError(
                    _KEY_OF[_POSE_KEYS[fld]],
                    getattr(self, _POSE_KEYS[fld]),
                    "a tool position must first be converted by the IK "
                    "(breaker.kinematics.site_poses.resolve_poses)",
                    self.path,
                )
            if q.shape != (boom.nq,):
                raise SiteError(
                    _KEY_OF[fld],
                    list(q),
                    f"needs {boom.nq} angles, one per joint of boom {boom.name!r}",
                    self.path,
                )
            bad = np.flatnonzero((q < boom.q_lower) | (q > boom.q_upper))
            if bad.size:
                i = int(bad[0])
                raise SiteError(
                    _KEY_OF[fld],
                    list(q),
                    f"joint {boom.joint_names[i]!r} at {q[i]:.6g} rad is outside "
                    f"[{boom.q_lower[i]:.6g}, {boom.q_upper[i]:.6g}]",
                    self.path,
                )


def sites_dir() -> Path:
    """The folder holding the shipped site files (installed wheel or source checkout)."""
    package = Path(__file__).resolve().parent.parent
    installed = package / "sites"
    if installed.is_dir():
        return installed
    return package.parent / "sites"


def site_names() -> tuple[str, ...]:
    """Names of the shipped sites (TOML file stems, one per shipped boom)."""
    return tuple(sorted(p.stem for p in sites_dir().glob("*.toml")))


def load_site(path: str | Path) -> Site:
    """Load a site from a TOML file.

    Raises:
        SiteError: The file is missing or invalid; the message names the key and value.
    """
    return Site.from_toml(path)


def default_site(boom_name: str) -> Site:
    """The shipped site for a shipped boom.

    Raises:
        UnknownName: No site ships for this boom name.
    """
    path = sites_dir() / f"{boom_name}.toml"
    if not path.is_file():
        raise UnknownName("site", boom_name, site_names())
    return Site.from_toml(path)
