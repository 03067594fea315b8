"""The autopilot's data: its settings, the depth sensor it reads, and what a session leaves.

:class:`AutopilotConfig` (how it works), :class:`RockRecord` (what it did about one tracked rock),
:class:`Proposal` (a target put to the operator), :class:`AutopilotResult` (a whole session).
The loop itself is :func:`breaker.runs.autopilot.run_autopilot`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from breaker.errors import InvalidParameter
from breaker.perception import BreakingPoint, PerceptionConfig, PointCloud, RockDetection, Scene
from breaker.plants.sim import ConvexRock


class Scanner(Protocol):
    """A depth sensor: one scan of the given rocks at a time (s)."""

    @property
    def period_s(self) -> float:
        """Time between scans (s)."""
        ...

    def scan(self, rocks: Sequence[ConvexRock], time_s: float = 0.0, occluders: Sequence[ConvexRock] = ()) -> PointCloud:
        """One scan of the rocks behind the occluders (the boom's links)."""
        ...


@dataclass(frozen=True)
class AutopilotConfig:
    """How the autopilot works.

    Attributes:
        max_attempts: Breaking attempts on one tracked rock before it is skipped (>= 1).
        max_motions: Breaking attempts in all (>= 1).
        scan_retries: Unusable scans in a row before the autopilot stops (>= 1).
        run_time_limit_s: Simulated time limit of one attempt (s).
        max_point_sigma_m: A breaking point less certain than this is not hammered (m).
        fragments: Least and most fragments of a broken rock (world model).
        slide_m: Range of how far a rock the tool slid off slides (m) (world model).
        perception: How scans are read.
        min_distance_m: Keep the boom's collision geometry this far from the grid frame and the
            seen pile in free travel (m) (a limit of the QP IK); None for no collision limit.
        collision_allowance_m: Added to ``min_distance_m`` in the IK for tracking and
            perception errors (m).
        monitor_every: With ``min_distance_m``, the true least distance is evaluated every this
            many control cycles of free travel (the report's ``min_distance_m``).
        require_approval: Every chosen target waits for the operator's decision (the ``gate``
            of :func:`run_autopilot`) before the boom moves; without a gate nothing moves.
    """

    max_attempts: int = 2
    max_motions: int = 40
    scan_retries: int = 3
    run_time_limit_s: float = 150.0
    max_point_sigma_m: float = 0.02
    fragments: tuple[int, int] = (2, 4)
    slide_m: tuple[float, float] = (0.08, 0.2)
    perception: PerceptionConfig = field(default_factory=PerceptionConfig)
    min_distance_m: float | None = None
    collision_allowance_m: float = 0.05
    monitor_every: int = 1
    require_approval: bool = False

    def __post_init__(self) -> None:
        if self.min_distance_m is not None and not (math.isfinite(self.min_distance_m) and self.min_distance_m >= 0.0):
            raise InvalidParameter("AutopilotConfig.min_distance_m", self.min_distance_m, "None or a finite distance >= 0 (m)")
        if not (math.isfinite(self.collision_allowance_m) and self.collision_allowance_m >= 0.0):
            raise InvalidParameter("AutopilotConfig.collision_allowance_m", self.collision_allowance_m, "a finite distance >= 0 (m)")
        for name in ("max_attempts", "max_motions", "scan_retries", "monitor_every"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, int) or v < 1:
                raise InvalidParameter(f"AutopilotConfig.{name}", v, "an integer >= 1")
        for name in ("run_time_limit_s", "max_point_sigma_m"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise InvalidParameter(f"AutopilotConfig.{name}", v, "a finite number > 0")
        if not 1 <= self.fragments[0] <= self.fragments[1]:
            raise InvalidParameter("AutopilotConfig.fragments", self.fragments, "1 <= low <= high")
        if not 0.0 <= self.slide_m[0] <= self.slide_m[1]:
            raise InvalidParameter("AutopilotConfig.slide_m", self.slide_m, "0 <= low <= high (m)")


@dataclass
class RockRecord:
    """What the autopilot did about one tracked rock.

    Attributes:
        track: Its track number.
        detected_s: Time of the first scan it was seen in (s).
        extents_m: Its measured extents at the latest scan (m).
        passes: Whether perception judged it to pass the grid.
        chosen_point_m: The breaking point of the latest attempt (m), or None.
        attempts: Breaking attempts on it.
        outcome: The sequence's outcome of the latest attempt, or None.
        broken: Whether the rock hammered in the latest attempt broke (simulator truth).
        time_s: Simulated time of its attempts (s).
        reason: Why it was skipped, or "".
        declined: Whether the operator skipped it (it is not proposed again).
    """

    track: int
    detected_s: float
    extents_m: tuple[float, float, float]
    passes: bool
    chosen_point_m: list[float] | None = None
    attempts: int = 0
    outcome: str | None = None
    broken: bool = False
    time_s: float = 0.0
    reason: str = ""
    declined: bool = False


@dataclass(frozen=True)
class Proposal:
    """A target the autopilot chose, put to the operator before the boom moves.

    Attributes:
        track: The rock's track number.
        rock: Its detection in the latest scan.
        point: The breaking point chosen on it (the target): its flattest face in reach.
        scene: The latest scan's perception.
        time_s: Simulated time of the scan (s).
    """

    track: int
    rock: RockDetection
    point: BreakingPoint
    scene: Scene
    time_s: float


#: What the operator's gate answers to a :class:`Proposal`.
APPROVE, SKIP, STOP = "approve", "skip", "stop"


@dataclass
class AutopilotResult:
    """A whole autopilot session.

    Attributes:
        rocks: One record per tracked rock, by track number.
        events: (time (s), words) in order: every scan and every motion.
        stop_reason: Why it stopped.
        time_s: Simulated time in all (s): scans and attempts.
        motions: Breaking attempts started.
        scans: Scans taken; ``unusable_scans`` of them refused.
        unusable_scans: Scans perception refused (no motion followed).
        blank_firing_s: Hammer on touching nothing, summed over attempts (s) (truth).
        grid_impacts: Touches of the grid by the tool (truth).
        broken: Rocks broken (truth).
        left_too_big: True rocks still on the grid that cannot pass it at the end.
        initial_too_big: True rocks at the start that cannot pass it.
        min_distance_m: Least distance of the boom's collision geometry to the grid frame and
            the pile over all travel, when measured (m), else None.
        final_q: The boom's joint positions at the end (rad) (truth).
    """

    rocks: dict[int, RockRecord]
    events: list[tuple[float, str]]
    stop_reason: str
    time_s: float
    motions: int
    scans: int
    unusable_scans: int
    blank_firing_s: float
    grid_impacts: int
    broken: int
    left_too_big: int
    initial_too_big: int
    min_distance_m: float | None
    final_q: np.ndarray

    @property
    def cleared(self) -> bool:
        """Whether no rock too big to pass is left (truth)."""
        return self.left_too_big == 0
