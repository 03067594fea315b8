"""The uncertainty envelope of a validation campaign: what each run draws, and the drawing.

A spec is a TOML file with sections ``[plant]``, ``[sensors]``, ``[rock]`` and ``[scenario]``
(``campaigns/default.toml`` is the shipped one and documents every key). Each entry of the first
three is a range ``[low, high]`` drawn uniformly, per link, valve, direction, actuator or sensor
where its name says so; a missing entry keeps the nominal value. ``[scenario] targets`` is
``"reachable"`` (any cell the sequence can serve, drawn uniformly) or a list of cells.
The rock's place and size come in one of two unit sets (:data:`ROCK_UNITS`,
:func:`rock_geometry`): scaled by the site (``top_height_scale``, ``center_offset_opening``,
``radius_opening``, ``flatness``: the shipped default, whose rocks lie on the grid over the chosen
cell, too big to pass it, as tall as their size implies) or in absolute metres (``top_offset_m``,
``center_offset_m``, ``radius_pitch``: ``campaigns/offcentre.toml``, rocks the cell may miss).
``[rock] shape`` is ``"flat"`` (the disc
without sides, the default without the key) or ``"convex"`` (:func:`shaped_rock`: a random convex
polyhedron from the run's own shape stream, :func:`shape_rng`, so every other draw stays as with
the flat disc). ``[plant] real_plants`` names plant URDFs of ``urdf/plants/`` (booms as they really behave,
e.g. ``thesis_boom``): each run then perturbs, instead of the controller's URDF, one base drawn
uniformly among the controller's URDF and those plants that reconstruct it (their
``<breaker:plant model="...">`` names the controller's boom); the choice comes from its own
stream (:func:`base_rng`), so every other draw stays as without the key.

Each run's generator is ``numpy.random.default_rng(SeedSequence([seed, index]))``: a run's draw
depends only on the campaign seed and its index, whichever machine or worker draws it.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from breaker.errors import InvalidParameter, UnknownName
from breaker.model.site import Site
from breaker.plants.sim import ConvexRock, Rock, random_rock
from breaker.plants.sim.convex_rock import ROCK_FRICTION, plan_view_centroid

#: Every spec key: (section, key) -> (lowest allowed, highest allowed, unit and meaning).
SPEC_KEYS: dict[tuple[str, str], tuple[float, float, str]] = {
    ("plant", "link_mass_scale"): (0.0, math.inf, "factor on each link's mass and inertia (hammer apart), > 0"),
    ("plant", "com_offset_m"): (-1.0, 1.0, "offset of each link's centre of mass, per axis (m)"),
    ("plant", "hammer_mass_scale"): (0.0, math.inf, "factor on the hammer's mass and inertia, > 0"),
    ("plant", "overlap_offset"): (-1.0, 1.0, "added to each valve's overlap, per direction (fraction of spool travel)"),
    ("plant", "flow_gain_scale"): (0.0, math.inf, "factor on each valve's nominal flow, > 0"),
    ("plant", "friction_scale"): (0.0, math.inf, "factor on each actuator's friction, > 0"),
    ("plant", "bulk_modulus_scale"): (0.0, math.inf, "factor on the oil's bulk modulus, > 0"),
    ("plant", "supply_pressure_offset_pa"): (-1.0e7, 1.0e7, "added to the supply pressure (Pa)"),
    ("plant", "side_flow_gain_scale"): (0.0, math.inf, "factor on a real plant's per-direction valve flow gains, > 0"),
    ("plant", "notch_scale"): (0.0, math.inf, "factor on a real plant's metering notches, >= 0"),
    ("plant", "hose_modulus_scale"): (0.0, math.inf, "factor on a real plant's hose wall modulus, > 0"),
    ("plant", "backlash_scale"): (0.0, math.inf, "factor on a real plant's gear backlash, >= 0"),
    ("plant", "command_delay_scale"): (0.0, math.inf, "factor on a real plant's command delay, >= 0"),
    ("plant", "counterbalance_crack_scale"): (0.0, math.inf, "factor on a real plant's counterbalance crack pressures, > 0"),
    ("plant", "counterbalance_pilot_ratio_scale"): (0.0, math.inf, "factor on a real plant's counterbalance pilot ratios, > 0"),
    ("plant", "counterbalance_time_constant_scale"): (0.0, math.inf, "factor on a real plant's counterbalance pilot lags, > 0"),
    ("sensors", "pressure_offset_pa"): (-1.0e7, 1.0e7, "fixed offset of each pressure sensor (Pa)"),
    ("sensors", "pressure_noise_pa"): (0.0, 1.0e7, "standard deviation of the pressure noise (Pa), >= 0"),
    ("sensors", "encoder_resolution_rad"): (0.0, 0.1, "joint encoder resolution (rad per count), >= 0"),
    ("sensors", "delay_s"): (0.0, 1.0, "sensor delay (s, rounded to whole control periods), >= 0"),
    ("rock", "top_offset_m"): (-10.0, 10.0, "rock top against the site's expected height (m)"),
    ("rock", "top_height_scale"): (0.0, 10.0, "rock top above the grid top in the site's expected rock heights, > 0"),
    ("rock", "center_offset_opening"): (0.0, 0.5, "distance of the rock's centre from the cell centre in cell openings, < 0.5 (inside the cell)"),
    ("rock", "radius_opening"): (0.5, 10.0, "rock radius in cell openings, > 0.5 (too big to pass the grid)"),
    ("rock", "flatness"): (0.0, 10.0, "rock height over its diameter at the least, > 0"),
    ("rock", "center_offset_m"): (0.0, 10.0, "distance of the rock's centre from the cell centre (m), >= 0"),
    ("rock", "radius_pitch"): (0.0, 10.0, "rock top radius in cell pitches, > 0"),
    ("rock", "break_time_s"): (0.0, math.inf, "hammering time the rock needs to break (s), > 0"),
    ("rock", "stiffness_n_m"): (0.0, math.inf, "rock contact stiffness (N/m), > 0"),
    ("rock", "min_feed_force_scale"): (0.0, math.inf, "factor on the hammer's breaking feed force, > 0"),
    ("rock", "friction"): (0.0, 2.0, "Coulomb friction of the tool on a convex rock (1), >= 0"),
    ("rock", "plateau"): (0.0, 0.9, "top ring radius of a convex rock over its base radius"),
    ("rock", "tilt_rad"): (0.0, 1.2, "largest tilt of a convex rock's top faces (rad)"),
    ("rock", "aspect"): (0.0, 1.0, "short over long axis of a convex rock's base, > 0"),
}
#: Keys whose drawn values must be strictly above their lowest allowed value.
_STRICT = {
    "link_mass_scale", "hammer_mass_scale", "flow_gain_scale", "friction_scale", "bulk_modulus_scale",
    "side_flow_gain_scale", "hose_modulus_scale", "counterbalance_crack_scale", "counterbalance_pilot_ratio_scale",
    "counterbalance_time_constant_scale",
    "radius_pitch", "top_height_scale", "radius_opening", "flatness", "break_time_s", "stiffness_n_m", "min_feed_force_scale", "aspect",
}
#: Pairs of keys that are one draw in two units (a spec gives at most one of each pair): the
#: absolute metres (or pitches) of the old envelope, or the units scaled by the site's cell opening
#: and expected rock height (:func:`rock_geometry`). Either maps the same uniform number, so a
#: spec in the old units draws exactly as before.
ROCK_UNITS = (
    ("rock.top_offset_m", "rock.top_height_scale"),
    ("rock.center_offset_m", "rock.center_offset_opening"),
    ("rock.radius_pitch", "rock.radius_opening"),
)
#: The rock shapes of ``[rock] shape``: the flat disc without sides, a convex polyhedron, or a
#: share ``[rock] convex_share`` of the runs convex (the others flat).
ROCK_SHAPES = ("flat", "convex", "mixed")
#: A convex rock is at least this tall above the grid top (m).
MIN_ROCK_HEIGHT_M = 0.05
SECTIONS = ("plant", "sensors", "rock", "scenario")


@dataclass(frozen=True)
class Envelope:
    """A validated campaign spec.

    Attributes:
        ranges: ``"section.key"`` -> (low, high), in the units of :data:`SPEC_KEYS`.
        targets: ``"reachable"`` or the cells to draw from.
        source: Where it was read from (for reproduction commands), or None.
        real_plants: Plant names of ``urdf/plants/`` the base of a run's plant is drawn among
            (with the controller's URDF), where they reconstruct the controller's boom.
        rock_shape: One of :data:`ROCK_SHAPES`: ``"mixed"`` draws a convex rock in a share
            ``convex_share`` of the runs, a flat disc in the others.
        convex_share: With ``"mixed"``, the probability of a convex rock (1), in [0, 1].
    """

    ranges: dict[str, tuple[float, float]] = field(default_factory=dict)
    targets: str | tuple[int, ...] = "reachable"
    source: str | None = None
    real_plants: tuple[str, ...] = ()
    rock_shape: str = "flat"
    convex_share: float = 0.5

    def __post_init__(self) -> None:
        if self.rock_shape not in ROCK_SHAPES:
            raise InvalidParameter("rock.shape", self.rock_shape, " or ".join(f'"{v}"' for v in ROCK_SHAPES))
        share = self.convex_share
        if isinstance(share, bool) or not isinstance(share, int | float) or not 0.0 <= share <= 1.0:
            raise InvalidParameter("rock.convex_share", share, "a number in [0, 1] (share of runs with a convex rock)")
        for name, rng in self.ranges.items():
            section, _, key = name.partition(".")
            _check_range(section, key, rng)
        if isinstance(self.targets, str):
            if self.targets != "reachable":
                raise InvalidParameter("scenario.targets", self.targets, '"reachable" or a list of cell numbers')
        elif not self.targets or not all(isinstance(c, int) and not isinstance(c, bool) for c in self.targets):
            raise InvalidParameter("scenario.targets", self.targets, '"reachable" or a non-empty list of cell numbers')
        for pair in ROCK_UNITS:
            if all(k in self.ranges for k in pair):
                raise InvalidParameter(pair[1], self.ranges[pair[1]], f"not together with {pair[0]} (the same draw in another unit)")
        if not isinstance(self.real_plants, tuple) or not all(isinstance(p, str) and p for p in self.real_plants):
            raise InvalidParameter("plant.real_plants", self.real_plants, "a list of plant names (urdf/plants/NAME.urdf)")

    def range(self, key: str) -> tuple[float, float] | None:
        """The range of ``"section.key"``, or None (nominal)."""
        return self.ranges.get(key)


def _check_range(section: str, key: str, value: object) -> tuple[float, float]:
    name = f"{section}.{key}"
    if (section, key) not in SPEC_KEYS:
        raise UnknownName(
            "campaign spec key", name,
            [f"{s}.{k}" for s, k in SPEC_KEYS] + ["plant.real_plants", "rock.shape", "rock.convex_share", "scenario.targets"],
        )
    if (
        not isinstance(value, list | tuple)
        or len(value) != 2
        or not all(isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) for v in value)
    ):
        raise InvalidParameter(name, value, "a range [low, high] of two finite numbers")
    lo, hi = float(value[0]), float(value[1])
    if lo > hi:
        raise InvalidParameter(name, value, "a range [low, high] with low <= high (inverted)")
    floor, ceil, meaning = SPEC_KEYS[(section, key)]
    too_low = lo <= floor if key in _STRICT else lo < floor
    if too_low or hi > ceil:
        raise InvalidParameter(name, value, f"within physics: {meaning} (allowed [{floor:g}, {ceil:g}])")
    return lo, hi


def parse_spec(data: dict[str, Any], source: str | None = None) -> Envelope:
    """An :class:`Envelope` from the TOML tables of a spec.

    Raises:
        UnknownName: An unknown section or key (the message names it).
        InvalidParameter: A range that is not two numbers, inverted, or out of physics.
    """
    ranges: dict[str, tuple[float, float]] = {}
    targets: str | tuple[int, ...] = "reachable"
    real_plants: Any = ()
    rock_shape: Any = "flat"
    convex_share: Any = 0.5
    for section, table in data.items():
        if section not in SECTIONS:
            raise UnknownName("campaign spec section", section, SECTIONS)
        if not isinstance(table, dict):
            raise InvalidParameter(section, table, "a table of keys")
        for key, value in table.items():
            if section == "scenario":
                if key != "targets":
                    raise UnknownName("campaign spec key", f"scenario.{key}", ["scenario.targets"])
                targets = value if isinstance(value, str) else tuple(value) if isinstance(value, list) else value
                continue
            if (section, key) == ("plant", "real_plants"):
                real_plants = tuple(value) if isinstance(value, list) else value
                continue
            if (section, key) == ("rock", "shape"):
                rock_shape = value
                continue
            if (section, key) == ("rock", "convex_share"):
                convex_share = value
                continue
            ranges[f"{section}.{key}"] = _check_range(section, key, value)
    if "convex_share" in data.get("rock", {}) and rock_shape != "mixed":
        raise InvalidParameter("rock.convex_share", convex_share, 'only with rock.shape = "mixed"')
    return Envelope(ranges, targets, source, real_plants, rock_shape, convex_share)


def load_spec(path: str | Path | None) -> Envelope:
    """Read a spec file; the shipped ``campaigns/default.toml`` when ``path`` is None.

    Raises:
        OSError: The file cannot be read.
        InvalidParameter: Not valid TOML, or a bad range (see :func:`parse_spec`).
        UnknownName: An unknown key.
    """
    p = default_spec_path() if path is None else Path(path)
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as err:
        raise InvalidParameter(str(p), "TOML", f"valid TOML ({err})") from None
    return parse_spec(data, str(p))


def default_spec_path() -> Path:
    """The shipped default envelope (``campaigns/default.toml``)."""
    here = Path(__file__).resolve().parent.parent
    for candidate in (here / "campaigns" / "default.toml", here.parent / "campaigns" / "default.toml"):
        if candidate.exists():
            return candidate
    return here.parent / "campaigns" / "default.toml"


def run_rng(seed: int, index: int) -> np.random.Generator:
    """The generator of run ``index`` of a campaign with ``seed`` (independent of the engine)."""
    return np.random.default_rng(np.random.SeedSequence([int(seed), int(index)]))


def base_rng(seed: int, index: int) -> np.random.Generator:
    """The separate generator of run ``index``'s base plant (``plant.real_plants``)."""
    return np.random.default_rng(np.random.SeedSequence([int(seed), int(index), 1]))


def physics_rng(seed: int, index: int) -> np.random.Generator:
    """The separate generator of run ``index``'s real-plant physics (:func:`~breaker.runs.perturb.perturb_real_physics`)."""
    return np.random.default_rng(np.random.SeedSequence([int(seed), int(index), 3]))


def shape_rng(seed: int, index: int) -> np.random.Generator:
    """The separate generator of run ``index``'s rock shape (``rock.shape = "convex"``)."""
    return np.random.default_rng(np.random.SeedSequence([int(seed), int(index), 2]))


def pick_rng(seed: int, index: int) -> np.random.Generator:
    """The separate generator of run ``index``'s choice of rock shape (``rock.shape = "mixed"``):
    the convex runs of a mixed campaign are those of the convex one, row for row, the flat ones
    those of the flat one."""
    return np.random.default_rng(np.random.SeedSequence([int(seed), int(index), 5]))


def run_shape(envelope: Envelope, seed: int, index: int) -> str:
    """The rock shape of run ``index``: the envelope's, or for ``"mixed"`` convex in a share
    ``convex_share`` of the runs (:func:`pick_rng`)."""
    if envelope.rock_shape != "mixed":
        return envelope.rock_shape
    return "convex" if float(pick_rng(seed, index).random()) < envelope.convex_share else "flat"


def size_rng(seed: int, index: int) -> np.random.Generator:
    """The separate generator of run ``index``'s rock flatness (``rock.flatness``)."""
    return np.random.default_rng(np.random.SeedSequence([int(seed), int(index), 4]))


def cell_opening(site: Site) -> float:
    """Clear width of a cell's opening (m): ``pitch - bar``, the pitch where the site gives no bar."""
    return site.opening_m if site.grid_bar_width_m is not None else site.cell_pitch_m


def rock_geometry(d: Drawer, site: Site, seed: int, index: int) -> tuple[float, float, float, float]:
    """Draw the rock's top height, centre offset and radius in the units the spec gives them.

    Three draws of ``d`` (top, offset and its direction, radius; see :data:`ROCK_UNITS`), each in
    metres (``top_offset_m`` around the expected top, ``center_offset_m``, ``radius_pitch`` in
    pitches) or scaled by the site: ``top_height_scale`` in expected rock heights above the grid
    top, ``center_offset_opening`` and ``radius_opening`` in cell openings (:func:`cell_opening`).
    With ``rock.flatness`` (from :func:`size_rng`) the rock is at least that fraction of its
    diameter tall; with ``top_height_scale`` its top stays at most half the site's clearance above
    the expected top (the tool moves over the cells a clearance above it).

    Returns:
        (top_z (m, base frame), centre offset (m), its direction (rad), radius (m)).
    """
    opening = cell_opening(site)
    expected = site.rock_top_height_m
    top_key, top = d.draw_either(ROCK_UNITS[0], 0.0)
    height = top * expected if top_key == ROCK_UNITS[0][1] else expected + top
    off_key, off = d.draw_either(ROCK_UNITS[1], 0.0)
    offset = off * opening if off_key == ROCK_UNITS[1][1] else off
    angle = 2.0 * math.pi * float(d.rng.random())
    d.values["rock.center_angle_rad"] = angle
    rad_key, rad = d.draw_either(ROCK_UNITS[2], 0.45)
    radius = rad * (opening if rad_key == ROCK_UNITS[2][1] else site.cell_pitch_m)
    if d.envelope.range("rock.flatness") is not None:
        size = Drawer(d.envelope, size_rng(seed, index))
        height = max(height, size.draw("rock.flatness", "rock.flatness", 0.5) * 2.0 * radius)
        d.values.update(size.values)
    if top_key == ROCK_UNITS[0][1]:
        height = min(height, expected + 0.5 * site.clearance_m)
    d.values["rock.height_m"], d.values["rock.offset_m"], d.values["rock.radius_m"] = height, offset, radius
    return site.grid_top_z_m + height, offset, angle, radius


def shaped_rock(
    envelope: Envelope, seed: int, index: int, disc: Rock, grid_top_z: float, values: dict[str, float],
    cell: tuple[float, float] | None = None,
) -> Rock | ConvexRock:
    """The run's rock in the envelope's shape: ``disc`` itself for ``"flat"``, else a convex rock
    in its place.

    The convex rock is centred where the disc is, with the disc's footprint: its outline seen
    from above has the disc's area ``pi r^2`` (a vertical descent meets either over the same
    area; the drawn aspect and jitter shape the outline, not its size). It lies on the grid
    top, its highest vertex at ``disc.top_z`` (at least :data:`MIN_ROCK_HEIGHT_M` above the
    grid); stiffness, break time and feed threshold are the disc's. Friction, plateau, tilt and
    aspect come from the spec (nominal without the key) and, with the polyhedron, from
    :func:`shape_rng`; they go into ``values`` (``rock.shape`` 0 flat, 1 convex). With ``cell``
    (the cell centre, m), a polyhedron whose outline leaves the vertical through it outside is
    moved towards it (the same shape) until the vertical meets it: the rock lies over the cell.
    """
    shape = run_shape(envelope, seed, index)
    values["rock.shape"] = float(ROCK_SHAPES.index(shape))
    if shape == "flat":
        return disc
    d = Drawer(envelope, shape_rng(seed, index))
    friction = d.draw("rock.friction", "rock.friction", ROCK_FRICTION)
    plateau = d.draw("rock.plateau", "rock.plateau", 0.4)
    tilt = d.draw("rock.tilt_rad", "rock.tilt_rad", 0.15)
    aspect = d.draw("rock.aspect", "rock.aspect", 1.0)
    values.update(d.values)
    top = max(disc.top_z, grid_top_z + MIN_ROCK_HEIGHT_M)
    state = d.rng.bit_generator.state

    def build(x: float, y: float) -> ConvexRock:
        d.rng.bit_generator.state = state
        return random_rock(
            d.rng, x, y, grid_top_z, top, disc.radius, plateau=plateau, tilt_rad=tilt, aspect=aspect,
            plan_area=math.pi * disc.radius**2,
            stiffness=disc.stiffness, damping=disc.damping, friction=friction, break_time=disc.break_time,
            min_feed_force=disc.min_feed_force,
        )

    rock = build(disc.x, disc.y)
    if cell is None:
        return rock
    # the outline's centroid where the disc's centre is, then towards the cell centre until the
    # vertical through it meets the rock (the same shape, moved)
    x0, y0 = 2.0 * np.array([disc.x, disc.y]) - plan_view_centroid(rock.vertices)
    for k in range(_RECENTRE_STEPS + 1):
        frac = 1.0 - k / _RECENTRE_STEPS
        rock = build(cell[0] + frac * (x0 - cell[0]), cell[1] + frac * (y0 - cell[1]))
        if math.isfinite(float(rock.ray_cast(np.array([cell[0], cell[1], top + 1.0]), _DOWN))):
            break
    assert rock is not None
    return rock


_RECENTRE_STEPS = 8
_DOWN = np.array([0.0, 0.0, -1.0])


class Drawer:
    """Draws named values from an envelope into a flat, ordered record.

    Every draw consumes the generator whether or not the key is in the spec, so adding a key to
    a spec leaves the other keys' draws unchanged.
    """

    def __init__(self, envelope: Envelope, rng: np.random.Generator):
        self.envelope = envelope
        self.rng = rng
        self.values: dict[str, float] = {}

    def draw_either(self, keys: tuple[str, ...], nominal: float) -> tuple[str, float]:
        """One draw for the first of ``keys`` the spec gives (in its own unit); the key and the
        value, or the first key and ``nominal`` when the spec gives none."""
        u = float(self.rng.random())
        for key in keys:
            rng = self.envelope.range(key)
            if rng is not None:
                self.values[key] = rng[0] + u * (rng[1] - rng[0])
                return key, self.values[key]
        self.values[keys[0]] = nominal
        return keys[0], nominal

    def draw(self, key: str, column: str, nominal: float) -> float:
        """Draw ``key`` (``"section.key"``) into ``column``; ``nominal`` when not in the spec."""
        u = float(self.rng.random())
        rng = self.envelope.range(key)
        value = nominal if rng is None else rng[0] + u * (rng[1] - rng[0])
        self.values[column] = value
        return value
