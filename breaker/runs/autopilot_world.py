"""The autopilot's simulated world: the pile's true rocks and what breaks and slides do to them.

This is the plant's side (:class:`PileWorld`); the autopilot sees it only through the depth sensor.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from breaker.model.site import Site
from breaker.plants.sim import ConvexRock, SimTruth
from breaker.plants.sim.pile import extents, passes_opening, settle, shifted, split_rock

if TYPE_CHECKING:
    from breaker.runs.autopilot import AutopilotConfig


class PileWorld:
    """The true pile the boom works on (the plant's side; the autopilot never reads it).

    Args:
        rocks: The rocks, base frame.
        site: The site (grid height, opening).
        seed: Seed of fragments and slides.
        config: Fragment and slide ranges.
    """

    def __init__(self, rocks: Sequence[ConvexRock], site: Site, seed: int, config: AutopilotConfig):
        self.rocks = list(rocks)
        self.site = site
        self.rng = np.random.default_rng(seed)
        self.config = config

    def too_big(self) -> int:
        """Rocks that cannot pass the grid."""
        return sum(not passes_opening(extents(r.vertices), self.site.opening_m) for r in self.rocks)

    def after(self, truth: SimTruth, hammered_at: np.ndarray) -> tuple[int, int]:
        """Apply an attempt's end (its truth): broken rocks split, rocks the tool slid off slide
        away from ``hammered_at`` (m), all settle. Returns (rocks broken, fragments that fell through)."""
        cfg, site = self.config, self.site
        out: list[ConvexRock] = []
        broken = fell = 0
        tip = np.asarray(hammered_at, float)
        for state, rock in zip(truth.rocks, self.rocks, strict=True):
            if state.broken:
                broken += 1
                n = int(self.rng.integers(cfg.fragments[0], cfg.fragments[1] + 1))
                for piece in split_rock(rock, self.rng, n):
                    if passes_opening(extents(piece.vertices), site.opening_m):
                        fell += 1
                    else:
                        out.append(piece)
            elif state.slips > 0:
                away = rock.center[:2] - tip[:2]
                norm = float(np.linalg.norm(away))
                yaw = math.atan2(away[1], away[0]) if norm > 1e-6 else float(self.rng.uniform(0, 2 * math.pi))
                d = float(self.rng.uniform(*cfg.slide_m))
                out.append(shifted(rock, d * math.cos(yaw), d * math.sin(yaw)))
            else:
                out.append(rock)
        self.rocks = settle(out, site.grid_top_z_m) if (broken or len(out) != len(self.rocks) or out != self.rocks) else out
        return broken, fell
