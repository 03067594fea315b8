"""What the sequence knows about its work: each target's result and the per-cycle log."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class TargetResult:
    """What the controller itself knows about one target (no ground truth).

    Attributes:
        target: The cell number.
        started_at: Time of :meth:`BreakingSequence.start` (s).
        contact_at: Time contact was detected (s), or None.
        broken_at: Time the break was detected (s), or None.
        settled_at: End of the settle dwell above the cell (s), or None.
        standby_at: Time standby was reached again (s), or None.
        outcome: ``"broken"``, ``"no_break"`` (time limit), ``"no_contact"`` (reached the
            floor), ``"no_hold"`` (contacts seen, but each time the tool went on down under the
            rising force reference, up to the allowed re-approaches), ``"no_feed"``
            (the feed force did not build up: the hammer never ran), ``"slipped"`` (the tool slid
            off the rock at every re-approach), ``"stopped"`` or ``"fault"``; None while running.
        reason: Words for the outcome.
        max_tracking_error_m: Largest tool tracking error in free motion while running (m).
        static_error_m: Tool error at the end of the settle dwell (m), or None.
        feed_force_n: Mean estimated feed force once established (N), or None.
        hammer_time_s: Time the hammer ran (s).
        withdrawn_contacts: Times (s) of contacts detected and then withdrawn before the hammer
            ran, because the tool kept going down under the rising force reference.
        air_contacts: Times (s) of the withdrawn contacts at which the force estimate never
            reached the hammer-on level: rises of the estimate in free air (a model or a boom
            that differs from it), counted apart from ``withdrawn_contacts``.
        slips: Slips of the tool on the rock the controller saw (:mod:`breaker.control.slip`).
    """

    target: int
    started_at: float
    contact_at: float | None = None
    broken_at: float | None = None
    settled_at: float | None = None
    standby_at: float | None = None
    outcome: str | None = None
    reason: str = ""
    max_tracking_error_m: float = 0.0
    static_error_m: float | None = None
    feed_force_n: float | None = None
    hammer_time_s: float = 0.0
    withdrawn_contacts: list[float] = field(default_factory=list)
    air_contacts: list[float] = field(default_factory=list)
    slips: int = 0
    _force_sum: float = field(default=0.0, repr=False)
    _force_n: int = field(default=0, repr=False)

    def add_feed_sample(self, force_n: float) -> None:
        """Count one estimate of the feed force (N) into :attr:`feed_force_n`, the running mean."""
        self._force_sum += force_n
        self._force_n += 1
        self.feed_force_n = self._force_sum / self._force_n

    def as_dict(self) -> dict[str, object]:
        """Plain data (SI units): the controller's own view, from encoders and pressures."""
        return {
            "target": self.target,
            "outcome": self.outcome,
            "reason": self.reason,
            "started_at_s": self.started_at,
            "contact_at_s": self.contact_at,
            "broken_at_s": self.broken_at,
            "settled_at_s": self.settled_at,
            "standby_at_s": self.standby_at,
            "measured_max_tracking_error_m": self.max_tracking_error_m,
            "measured_static_error_m": self.static_error_m,
            "estimated_feed_force_n": self.feed_force_n,
            "hammer_time_s": self.hammer_time_s,
            "withdrawn_contacts_s": list(self.withdrawn_contacts),
            "air_contacts_s": list(self.air_contacts),
            "slips": self.slips,
        }


@dataclass
class CycleLog:
    """Per-cycle record kept by the sequence (lists of equal length)."""

    time: list[float] = field(default_factory=list)
    phase: list[str] = field(default_factory=list)
    x0: list[np.ndarray] = field(default_factory=list)
    x_ref: list[np.ndarray] = field(default_factory=list)
    x: list[np.ndarray] = field(default_factory=list)
    tool_axis: list[np.ndarray] = field(default_factory=list)
    q_ref: list[np.ndarray] = field(default_factory=list)
    force: list[np.ndarray] = field(default_factory=list)
    force_ref: list[float] = field(default_factory=list)
    detection_force: list[float] = field(default_factory=list)
    hammer: list[bool] = field(default_factory=list)
    spool: list[np.ndarray] = field(default_factory=list)
