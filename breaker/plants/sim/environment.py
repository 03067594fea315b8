"""What the tool tip meets: the grid top at the site's height, rocks, the hammer, an injected force.

The grid top (at ``SimConfig.grid_top_z``, the site's ``grid.top_z_m``) and every flat rock
(:class:`~breaker.plants.sim.rock.Rock`) push up on the tool tip as unilateral spring-dampers;
a convex rock (:class:`~breaker.plants.sim.convex_rock.ConvexRock`) pushes along the normal of
its nearest face with Coulomb friction (:mod:`breaker.plants.sim.contact`), so an off-centre or
sloped contact pushes sideways and the tool can slide off. Touches of the grid are counted as
impacts; a rock breaks after its drawn hammering time with enough feed force (its contact force,
the normal force for a convex rock, low-passed over one blow period). The hammer adds a
sinusoidal percussive force along the tool axis at its blow frequency and counts blank-firing
time (hammer on, tool touching nothing).

The integrators treat the contact stiffness and damping implicitly along one direction,
:attr:`Environment.normal` (Z for the grid and flat rocks; the normal of a convex rock's face;
with several contacts of different normals at once, their stiffness-weighted mean direction, the
summed stiffness); the friction's stick spring is explicit.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from breaker.errors import InvalidParameter
from breaker.model.hydraulics import Hydraulics
from breaker.plants.sim.config import SimConfig
from breaker.plants.sim.contact import SurfaceContact
from breaker.plants.sim.convex_rock import ConvexRock
from breaker.plants.sim.rock import Rock, RockState

ENGAGE_MARGIN = 0.05
"""Height above the highest contact surface below which the integrators evaluate contacts (m)."""



class _RockRuntime:
    __slots__ = (
        "above",
        "break_time",
        "broken",
        "broken_at",
        "feed",
        "first_contact",
        "flat",
        "force",
        "hammered",
        "in_contact",
        "rock",
        "surface",
        "threshold",
    )

    def __init__(self, rock: Rock | ConvexRock, break_time: float, threshold: float, tip_radius: float):
        self.rock = rock
        self.surface = SurfaceContact(rock, tip_radius) if isinstance(rock, ConvexRock) else None
        self.flat = rock if isinstance(rock, Rock) else None
        self.break_time = break_time
        self.threshold = threshold
        self.hammered = 0.0
        self.broken = False
        self.broken_at: float | None = None
        self.in_contact = False
        self.first_contact: float | None = None
        self.force = 0.0
        self.feed = 0.0
        self.above = True  # the tip came over the top face from above (contact may engage)


class Environment:
    """Contacts, hammer and injected force at the tool tip, with their bookkeeping.

    Args:
        config: Simulator settings (grid height, stiffness, damping, impact separation).
        hydraulics: The boom's hydraulics (the hammer).
        rocks: Rocks on the grid, flat or convex.
        rng: The simulator's generator (break times are drawn from it, in rock order).
        tool_axis_joint: The tool axis in the tool's joint frame.
        tip_radius: Radius of the tool tip (m) against convex rocks (flat ones see a point).

    Attributes:
        hammer: Whether the hammer runs.
        t: Simulation time (s), advanced by the integrators.
        engage_z: Tool height below which contacts must be evaluated (m).
        normal: The direction of the implicit contact stiffness of the last evaluation (unit,
            base frame), or None for Z.
        needs_velocity: Whether :meth:`tip_force` needs the horizontal tip velocity (a convex
            rock is present).
    """

    def __init__(
        self, config: SimConfig, hydraulics: Hydraulics, rocks: Sequence[Rock | ConvexRock],
        rng: np.random.Generator, tool_axis_joint: np.ndarray, tip_radius: float = 0.0,
    ):
        self.config = cfg = config
        hammer = hydraulics.hammer
        h = cfg.physics_step
        self._blow_w = 2.0 * math.pi * hammer.blow_frequency
        self._feed_alpha = h / (h + 1.0 / hammer.blow_frequency)  # one blow period low-pass
        self._perc = hammer.percussive_force
        self._axis_joint = tool_axis_joint
        self._min_feed, self._tip_radius = hammer.min_feed_force, tip_radius
        self._grid_z = cfg.grid_top_z
        self.contact: str | None = None
        self.set_rocks(rocks, rng)
        self.grid_contact = False
        self.grid_armed = True
        self.grid_impacts = 0
        self.blank = 0.0
        self.first_contact: float | None = None
        self.tool_force = np.zeros(3)
        self.hammer = False
        self.t = 0.0
        self.f_ext = np.zeros(3)
        self.f_ext_xyz = (0.0, 0.0, 0.0)
        self.f_ext_fn: Callable[[float], Sequence[float]] | None = None
        self.ext_on = False

    def set_rocks(self, rocks: Sequence[Rock | ConvexRock], rng: np.random.Generator) -> None:
        """Put these rocks on the grid in place of the present ones (fresh, unhammered; break
        times drawn from ``rng`` in rock order); the tip must be off every rock."""
        cfg, tip_radius = self.config, self._tip_radius
        self.rocks = []
        for rock in rocks:
            lo, hi = rock.break_range
            bt = lo if hi == lo else float(rng.uniform(lo, hi))
            thr = self._min_feed if rock.min_feed_force is None else rock.min_feed_force
            self.rocks.append(_RockRuntime(rock, bt, thr, tip_radius))
        floor = cfg.grid_top_z if cfg.grid else -math.inf
        tops = [r.rock.top_z + (tip_radius if r.surface is not None else 0.0) for r in self.rocks]
        self.engage_z = max([floor, *tops]) + ENGAGE_MARGIN
        self.normal: tuple[float, float, float] | None = None
        self.needs_velocity = any(r.surface is not None for r in self.rocks)
        self._names = [f"rock {i}" for i in range(len(self.rocks))]
        if self.contact is not None and self.contact.startswith("rock"):
            self.contact = None

    # ------------------------------------------------------------------ the injected force
    def set_tool_force(self, force: np.ndarray | Sequence[float] | None) -> None:
        """Set the injected tool-tip force (N, base frame); None removes it.

        Raises:
            InvalidParameter: Not three finite numbers.
        """
        if force is None:
            self.f_ext = np.zeros(3)
            self.f_ext_xyz = (0.0, 0.0, 0.0)
            self.ext_on = False
            return
        f = np.asarray(force, dtype=float)
        if f.shape != (3,) or not np.all(np.isfinite(f)):
            raise InvalidParameter("tool force", force, "three finite numbers (N)")
        self.f_ext = f.copy()
        self.f_ext_xyz = (float(f[0]), float(f[1]), float(f[2]))
        self.ext_on = bool(np.any(f != 0.0))

    def active(self, tool_z: float) -> bool:
        """Whether a step must evaluate the tip forces (hammer, injected force, or near a surface)."""
        return self.hammer or self.ext_on or tool_z < self.engage_z

    # ------------------------------------------------------------------ forces on the tip
    def tip_force(
        self, tool: np.ndarray, zd: float, joint_placement: Any, h: float, vxy: tuple[float, float] = (0.0, 0.0)
    ) -> tuple[float, float, float, float, float]:
        """Force on the tool tip over the step starting at :attr:`t` (N, base frame), with the
        contact stiffness (N/m) and damping (N s/m) along :attr:`normal`; updates the contact
        bookkeeping.

        Args:
            tool: Tool tip position at the half step (m).
            zd: Its vertical velocity (m/s).
            joint_placement: Pose of the tool's joint (a ``pin.SE3``): the tool axis.
            h: The step (s); the percussion is taken at its middle.
            vxy: Its horizontal velocity (m/s), needed with convex rocks
                (:attr:`needs_velocity`).
        """
        fcx, fcy, fz, kz, cz = self._contacts(float(tool[0]), float(tool[1]), float(tool[2]), zd, vxy, h)
        fx, fy, fz_ext = self.f_ext_xyz
        fx += fcx
        fy += fcy
        fz += fz_ext
        if self.hammer:
            axis = joint_placement.rotation @ self._axis_joint
            a = self._perc * math.sin(self._blow_w * (self.t + 0.5 * h))
            fx += a * float(axis[0])
            fy += a * float(axis[1])
            fz += a * float(axis[2])
        return fx, fy, fz, kz, cz

    def no_contact(self) -> None:
        """Record a step with the tip far above every surface."""
        self.grid_armed = True
        for r in self.rocks:
            r.above = True
        if self.contact is None and not self.grid_contact:
            return
        self.grid_contact = False
        self.normal = None
        for r in self.rocks:
            r.in_contact = False
            r.force = 0.0
            if r.surface is not None:
                r.surface.release()
        self.tool_force[:] = 0.0
        self.contact = None

    def _contacts(
        self, x: float, y: float, z: float, zd: float, vxy: tuple[float, float], h: float
    ) -> tuple[float, float, float, float, float]:
        fx = fy = 0.0
        fz = 0.0
        kz = 0.0
        cz = 0.0
        contact: str | None = None
        for i, r in enumerate(self.rocks):
            r.in_contact = False
            r.force = 0.0
            rock = r.flat
            if rock is None:
                continue  # convex: below
            if z >= rock.top_z:
                r.above = True
                continue
            if (x - rock.x) ** 2 + (y - rock.y) ** 2 > rock.radius**2:
                r.above = False  # below the top beside the rock: it cannot engage from the side
                continue
            if r.broken or not r.above:
                continue
            fk = rock.stiffness * (rock.top_z - z) - rock.damping * zd
            if fk <= 0.0:
                continue
            r.in_contact = True
            r.force = fk
            if r.first_contact is None:
                r.first_contact = self.t
            fz += fk
            kz += rock.stiffness
            cz += rock.damping
            contact = self._names[i]
        kdx = kdy = kdz = 0.0  # stiffness-weighted normals of convex contacts
        k_conv = 0.0  # their summed stiffness
        if self.needs_velocity:
            p, v = (x, y, z), (vxy[0], vxy[1], zd)
            for i, r in enumerate(self.rocks):
                surface = r.surface
                if surface is None:
                    continue
                if r.broken:
                    surface.release()
                    continue
                f = surface.evaluate(p, v, h, self.t)
                if f is None:
                    continue
                r.in_contact = True
                r.force = surface.normal_force
                if r.first_contact is None:
                    r.first_contact = self.t
                fx += f[0]
                fy += f[1]
                fz += f[2]
                k = surface.rock.stiffness
                nx, ny, nz = surface.normals[surface.face]
                kdx += k * nx
                kdy += k * ny
                kdz += k * nz
                k_conv += k
                kz += k
                cz += surface.rock.damping
                contact = self._names[i]
        grid = False
        cfg = self.config
        zg = z - self._grid_z  # height above the grid top
        if zg < 0.0 and cfg.grid:
            fg = -cfg.grid_stiffness * zg - cfg.grid_damping * zd
            if fg > 0.0:
                grid = True
                fz += fg
                kz += cfg.grid_stiffness
                cz += cfg.grid_damping
                contact = "grid" if contact is None else contact
        if grid and self.grid_armed:
            self.grid_impacts += 1
            self.grid_armed = False
        elif zg > cfg.impact_separation:
            self.grid_armed = True
        self.grid_contact = grid
        if contact is not None and self.first_contact is None:
            self.first_contact = self.t
        self.contact = contact
        if k_conv > 0.0:  # with the Z stiffness of flat rocks and the grid
            kdz += kz - k_conv
            norm = math.sqrt(kdx * kdx + kdy * kdy + kdz * kdz)
            self.normal = (kdx / norm, kdy / norm, kdz / norm)
        else:
            self.normal = None
        self.tool_force[0] = fx
        self.tool_force[1] = fy
        self.tool_force[2] = fz
        return fx, fy, fz, kz, cz

    # ------------------------------------------------------------------ hammering
    def account(self, h: float) -> None:
        """Feed-force filter, hammering and blank-firing time over a step of ``h`` (s)."""
        alpha = self._feed_alpha
        for r in self.rocks:
            r.feed += alpha * (r.force - r.feed)
        if not self.hammer:
            return
        if self.contact is None:
            self.blank += h
            return
        for r in self.rocks:
            if r.in_contact and not r.broken and r.feed >= r.threshold:
                r.hammered += h
                if r.hammered >= r.break_time:
                    r.broken = True
                    r.broken_at = self.t + h

    def rock_states(self) -> tuple[RockState, ...]:
        """Ground truth of every rock, in the order given."""
        return tuple(
            RockState(
                r.rock, r.break_time, r.hammered, r.broken, r.broken_at, r.in_contact, r.first_contact, r.force, r.feed,
                *_slip_record(r.surface),
            )
            for r in self.rocks
        )


def _slip_record(surface: SurfaceContact | None) -> tuple[int, float, bool, float | None, tuple[float, float, float] | None]:
    """A convex rock's slips, sliding distance, sliding now, last slip time and contact normal."""
    if surface is None:
        return 0, 0.0, False, None, None
    n = surface.normal
    normal = (float(n[0]), float(n[1]), float(n[2])) if surface.in_contact else None
    return surface.slips, surface.slide_distance, surface.sliding, surface.last_slip_time, normal
