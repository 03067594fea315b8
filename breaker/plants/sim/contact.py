"""The contact law of a tool tip on a convex rock: penalty along the face normal, regularised Coulomb.

The tip is a sphere of radius ``r`` (the ``radius`` of the URDF's ``<breaker:tool>``, 0 for a
point). With ``d = max_i (n_i . p - b_i)`` over the rock's face planes at the tip centre ``p``
(:meth:`~breaker.plants.sim.convex_rock.ConvexRock.plane_distance`, face ``i*``), the depth is
``delta = r - d`` and the normal ``n = n_i*``. In contact (``delta > 0``):

* normal force ``F_n = max(k delta - c (n . v), 0)`` along ``n`` (``k``, ``c`` the rock's
  stiffness and damping, ``v`` the tip velocity): never pulling,
* friction, regularised Coulomb with a stick spring (an elasto-plastic "bristle"): an anchor
  point is laid where the contact starts; the tangential stretch is ``s = P_t (p - anchor)``
  (``P_t = I - n n^T``) and the trial force ``F_try = -k_t s - c_t v_t``. If
  ``|F_try| <= mu F_n`` the tip sticks (the force is ``F_try``: a tangential load below the
  cone moves the tip only ``F/k_t``, with no creep); otherwise it slips: ``F_t = mu F_n
  F_try / |F_try|`` and the anchor is moved so the spring holds exactly that force
  (``s = -F_t / k_t``). Sliding dissipates ``mu F_n |v_t|``; the stuck spring stores and returns
  its energy. The anchor is dropped when the contact ends.

A slip, for the truth record, is one sliding episode (consecutive slipping steps) whose sliding
distance exceeds :data:`SLIP_DISTANCE`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from breaker.model.description import BoomDescription
from breaker.plants.sim.convex_rock import ConvexRock

SLIP_DISTANCE = 0.01
"""Sliding distance (m) from which one sliding episode counts as a slip in the truth record."""


def tool_tip_radius(description: BoomDescription) -> float:
    """The tool tip's radius (m), read and checked by the model layer (``tool_radius_m``)."""
    return description.tool_radius_m


class SurfaceContact:
    """The contact state of the tool tip on one convex rock (anchor, sliding bookkeeping).

    Args:
        rock: The rock.
        tip_radius: Radius of the tool tip (m), >= 0.

    Attributes:
        in_contact: The tip touched the rock in the last evaluation.
        sliding: The friction was at the cone in the last evaluation.
        face: The face touched last, or -1.
        normals: The rock's face normals as float triples.
        normal_force: Last normal force magnitude (N).
        force: Last total force on the tip (N, base frame), a tuple.
        slips: Sliding episodes longer than :data:`SLIP_DISTANCE` so far.
        slide_distance: Total sliding distance (m).
        episode: Sliding distance of the current episode (m).
        last_slip_time: Time the last counted slip started counting (s), or None.
    """

    __slots__ = (
        "_anchor",
        "episode",
        "face",
        "force",
        "in_contact",
        "last_slip_time",
        "normal_force",
        "normals",
        "rock",
        "slide_distance",
        "sliding",
        "slips",
        "tip_radius",
    )

    def __init__(self, rock: ConvexRock, tip_radius: float = 0.0):
        self.rock = rock
        self.tip_radius = float(tip_radius)
        self.normals = [(float(n[0]), float(n[1]), float(n[2])) for n in rock.normals]
        self._anchor: tuple[float, float, float] | None = None
        self.in_contact = False
        self.sliding = False
        self.face = -1
        self.normal_force = 0.0
        self.force = (0.0, 0.0, 0.0)
        self.slips = 0
        self.slide_distance = 0.0
        self.episode = 0.0
        self.last_slip_time: float | None = None

    def release(self) -> None:
        """The tip is away from the rock: drop the anchor, end any sliding episode."""
        self._anchor = None
        self.in_contact = False
        self.sliding = False
        self.episode = 0.0
        self.normal_force = 0.0
        self.force = (0.0, 0.0, 0.0)
        self.face = -1

    def evaluate(
        self, p: Sequence[float], v: Sequence[float], h: float, t: float
    ) -> tuple[float, float, float] | None:
        """The rock's force on the tip (N, base frame) over a step, or None without contact.

        Args:
            p: Tip centre (m).
            v: Tip velocity (m/s).
            h: The step (s): the sliding distance of the step is ``|v_t| h``.
            t: Time at the step (s), for the slip record.
        """
        rock = self.rock
        px, py, pz = float(p[0]), float(p[1]), float(p[2])
        d_all = rock.normals @ np.array((px, py, pz)) - rock.offsets
        face = int(d_all.argmax())
        depth = self.tip_radius - float(d_all[face])
        if depth <= 0.0:
            self.release()
            return None
        nx, ny, nz = self.normals[face]
        vx, vy, vz = float(v[0]), float(v[1]), float(v[2])
        vn = nx * vx + ny * vy + nz * vz
        fn = rock.stiffness * depth - rock.damping * vn
        if fn <= 0.0:
            self.release()
            return None
        if self._anchor is None:
            self._anchor = (px, py, pz)
        ax, ay, az = self._anchor
        rx, ry, rz = px - ax, py - ay, pz - az
        rn = nx * rx + ny * ry + nz * rz
        kt, ct = rock.friction_stiffness, rock.friction_damping
        # tangential stretch s = P_t (p - anchor), tangential velocity v_t = P_t v
        tvx, tvy, tvz = vx - vn * nx, vy - vn * ny, vz - vn * nz
        ftx = -kt * (rx - rn * nx) - ct * tvx
        fty = -kt * (ry - rn * ny) - ct * tvy
        ftz = -kt * (rz - rn * nz) - ct * tvz
        limit = rock.friction * fn
        mag = math.sqrt(ftx * ftx + fty * fty + ftz * ftz)
        slipping = mag > limit
        if slipping:
            scale = limit / mag
            ftx, fty, ftz = ftx * scale, fty * scale, ftz * scale
            # the anchor follows: the stick spring holds exactly the sliding force
            self._anchor = (px + ftx / kt - rn * nx, py + fty / kt - rn * ny, pz + ftz / kt - rn * nz)
            step = math.sqrt(tvx * tvx + tvy * tvy + tvz * tvz) * h
            self.slide_distance += step
            before = self.episode
            self.episode += step
            if before < SLIP_DISTANCE <= self.episode:
                self.slips += 1
                self.last_slip_time = t
        else:
            self.episode = 0.0
        self.in_contact = True
        self.sliding = slipping
        self.face = face
        self.normal_force = fn
        self.force = force = (fn * nx + ftx, fn * ny + fty, fn * nz + ftz)
        return force

    @property
    def normal(self) -> np.ndarray:
        """The last contact normal (unit, outward of the rock; +Z before any contact)."""
        return np.array(self.normals[self.face]) if self.face >= 0 else np.array([0.0, 0.0, 1.0])
