"""Rocks lying on the grid: unilateral contacts with the tool tip that break under hammering."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

from breaker.errors import InvalidParameter

if TYPE_CHECKING:
    from breaker.plants.sim.convex_rock import ConvexRock

ROCK_STIFFNESS = 3.0e7
"""Default contact stiffness of a rock on the tool tip (N/m): a boulder of a few decimetres on a
grid seen through the tool's steel (the environment stiffness the impedance gains are designed
for; ``SequenceConfig.environment_stiffness`` in the control layer is the same number)."""

ROCK_DAMPING = 2.0e5
"""Default contact damping of a rock (N s/m)."""


@dataclass(frozen=True)
class Rock:
    """A rock on the grid, seen by the tool tip as a flat-topped cylinder.

    The tool tip touches the rock when it is within ``radius`` of the rock's vertical axis and
    below ``top_z``; the rock then pushes up on the tip with ``stiffness * depth + damping *
    depth_rate`` (never pulling). Contact engages only when the tip came over the top face from
    above; a tip that moves in from the side below the top passes through (rock sides are not
    modelled). The rock breaks once it has been hammered (hammer on, contact force low-passed
    over one blow period at least the feed-force threshold) for ``break_time`` seconds in
    total, drawn from the simulator's seeded generator when a range is given; its contact then
    vanishes.

    Attributes:
        x: Axis position in the base frame (m).
        y: Axis position in the base frame (m).
        top_z: Height of the top face, base frame (m) (absolute, not above the grid top).
        radius: Radius of the top face (m).
        stiffness: Contact stiffness (N/m), :data:`ROCK_STIFFNESS` by default.
        damping: Contact damping (N s/m).
        break_time: Hammering time to break (s): a number, or a ``(low, high)`` range drawn
            uniformly.
        min_feed_force: Feed force that counts as hammering (N); None takes the hammer's
            ``min_feed_force`` from the boom's URDF.
    """

    x: float
    y: float
    top_z: float
    radius: float = 0.3
    stiffness: float = ROCK_STIFFNESS
    damping: float = ROCK_DAMPING
    break_time: float | tuple[float, float] = (2.0, 8.0)
    min_feed_force: float | None = None

    def __post_init__(self) -> None:
        for name in ("x", "y", "top_z"):
            if not math.isfinite(getattr(self, name)):
                raise InvalidParameter(f"Rock.{name}", getattr(self, name), "finite (m)")
        for name in ("radius", "stiffness"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0.0):
                raise InvalidParameter(f"Rock.{name}", value, "a finite number > 0")
        if not (math.isfinite(self.damping) and self.damping >= 0.0):
            raise InvalidParameter("Rock.damping", self.damping, "a finite number >= 0 (N s/m)")
        lo, hi = self.break_range
        if not (math.isfinite(lo) and math.isfinite(hi) and 0.0 < lo <= hi):
            raise InvalidParameter("Rock.break_time", self.break_time, "a time > 0 or a (low, high) range with 0 < low <= high (s)")
        if self.min_feed_force is not None and not self.min_feed_force >= 0.0:
            raise InvalidParameter("Rock.min_feed_force", self.min_feed_force, "None or >= 0 (N)")

    @property
    def break_range(self) -> tuple[float, float]:
        """The break time range (low, high) (s)."""
        if isinstance(self.break_time, tuple):
            return float(self.break_time[0]), float(self.break_time[1])
        return float(self.break_time), float(self.break_time)

    def covers(self, x: float, y: float) -> bool:
        """Whether the point (x, y) (m) lies over the rock's top face."""
        return (x - self.x) ** 2 + (y - self.y) ** 2 <= self.radius**2


@dataclass(frozen=True)
class RockState:
    """What happened to one rock (ground truth).

    Attributes:
        rock: The rock.
        break_time: Its drawn hammering time to break (s).
        hammered_time: Hammering with enough feed force so far (s).
        broken: Whether it has broken.
        broken_at: Simulation time it broke (s), or None.
        in_contact: Whether the tool touches it now.
        first_contact_time: Simulation time the tool first touched it (s), or None.
        contact_force: Its force on the tool tip now, upwards (N); for a convex rock the
            normal force.
        feed_force: The contact force low-passed over one blow period (N), which the
            hammering threshold is compared with.
        slips: Sliding episodes of the tool on it longer than
            :data:`~breaker.plants.sim.contact.SLIP_DISTANCE` (convex rocks; 0 for flat ones).
        slide_distance: Total distance the tool slid on it (m).
        sliding: Whether the tool slides on it now (friction at the cone).
        last_slip_time: Time the last slip was counted (s), or None.
        contact_normal: The normal of the face touched now (unit, outward), or None.
    """

    rock: Rock | ConvexRock
    break_time: float
    hammered_time: float
    broken: bool
    broken_at: float | None
    in_contact: bool
    first_contact_time: float | None
    contact_force: float
    feed_force: float
    slips: int = 0
    slide_distance: float = 0.0
    sliding: bool = False
    last_slip_time: float | None = None
    contact_normal: tuple[float, float, float] | None = None
