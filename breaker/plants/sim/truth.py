"""The simulator's ground truth: what tests and reports may see, controllers never."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from breaker.plants.sim.rock import RockState


def frozen(array: np.ndarray) -> np.ndarray:
    """A read-only float copy of ``array``."""
    out = np.array(array, dtype=float)
    out.setflags(write=False)
    return out


@dataclass(frozen=True)
class SimTruth:
    """The simulator's ground truth at one instant (for tests and reports, not controllers).

    Arrays are read-only copies.

    Attributes:
        time: Simulation time (s).
        q: True joint positions (rad).
        v: True joint velocities (rad/s).
        p1: True port A (piston side) pressures (Pa), actuator order.
        p2: True port B (rod side) pressures (Pa).
        spool: Actual spool positions, fractions of travel.
        strokes: Actuator strokes (m; rad of shaft for motors).
        stroke_rates: Their rates (m/s; rad/s).
        actuator_forces: Hydraulic forces p1 A1 - p2 A2 (N; N m of shaft for motors).
        tool_position: Tool tip in the base frame (m).
        tool_force: Force of rocks and grid on the tool tip, base frame (N): normal and friction
            forces of convex rocks included.
        contact: What the tool touches: ``"rock <i>"``, ``"grid"``, or None.
        rocks: State of every rock, in the order given.
        grid_impacts: Number of times the tool has touched the grid (a touch counts again only
            after the tip has risen ``SimConfig.impact_separation`` above it).
        blank_firing_time: Time the hammer was on while the tool touched nothing (s).
        first_contact_time: Time the tool first touched a rock or the grid (s), or None.
        hammer_on: Whether the hammer runs.
        external_force: The injected force at the tool tip (N).
    """

    time: float
    q: np.ndarray
    v: np.ndarray
    p1: np.ndarray
    p2: np.ndarray
    spool: np.ndarray
    strokes: np.ndarray
    stroke_rates: np.ndarray
    actuator_forces: np.ndarray
    tool_position: np.ndarray
    tool_force: np.ndarray
    contact: str | None
    rocks: tuple[RockState, ...]
    grid_impacts: int
    blank_firing_time: float
    first_contact_time: float | None
    hammer_on: bool
    external_force: np.ndarray

    @property
    def slips(self) -> int:
        """Slips of the tool on the rocks so far (sliding episodes, summed over the rocks)."""
        return sum(r.slips for r in self.rocks)
