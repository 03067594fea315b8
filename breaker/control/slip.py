"""Slip of the tool on a rock, from evidence the controller has: the measured tool position and
the force estimate.

A tool on a sloped face or near a rock's edge is pushed sideways by the rock (the face normal
tilts away from the vertical) and slides once that push exceeds what friction holds. While the
hammer runs on a contact, :class:`SlipWatch` declares a slip on any of:

* the measured tool tip has moved more than ``slip_lateral_m`` sideways from where contact was
  declared while the rock still pushes back at the feed force, and down along the way by at
  least ``slide_slope`` times that (it slides down a face of the rock; the sideways part of the
  fall after a true break comes with the force gone and does not count). A tool that moves
  sideways at its height has a flat top under it that holds the feed: the boom drifts across the
  rock (a slew in its valve overlap, the thesis plant), nothing slides off; where the drift
  reaches the rock's edge the force drops after the sideways motion, a slide off (below),
* the force estimate drops below the break threshold with the tool going down (what reads as a
  break) after the tool moved more than ``slip_recent_m`` sideways over ``slip_window_s`` with
  the rock still pushing back, ending 0.1 s before the drop (it slid off an edge; a tool on a
  rock that breaks stands still until the rock gives way, and the detection's delay, in which the
  fall already moves it, is left out),
* the same drop after the estimated force turned sideways: its horizontal part over its
  vertical part (the force direction from the pressures of all cylinders), averaged over the
  ``lag_s`` before the left-out delay, moved by more than ``turn_ratio`` from what it was over
  the first ``window_s`` of established hammering. A slide off an edge first tilts the force (the contact moves onto the edge or the flank,
  whose normal leans outwards, and the tool slides along it) and only then loses it; a break
  drops the force along the hammer axis, its direction unchanged until the rock gives way, with
  the tool going down. The motion alone cannot tell them apart within the detection's delay (a
  break's fall carries the tool about as far sideways as a slide does); the force's direction
  before the drop can,
* the force estimate has dropped below the break threshold and stays there for ``slip_lost_s``
  without the tool going down (the tool is beside the rock, not through it: no break); not while
  the tool is above the height the rock held it at (a bounce off the rock: the hammer pauses
  and the feed presses it back),
* the estimated force, above the contact threshold, is tilted from the vertical by more than
  ``slip_tilt_ratio`` (horizontal over vertical) for ``slip_tilt_s``: the tool sits on a face
  that steep, which a steel tool on rock (friction 0.4-0.7) does not hold once it is pushed;
  with the tool moved as such a slide moves it, along the force and down the face (``recent_m``
  sideways, ``slide_slope`` down): the estimate's sideways part alone is what a wrong model
  fakes.

On a slip the sequence stops the hammer, lifts the tool straight up to the travel height and
re-approaches, shifted by ``slip_shift_m`` against the slide (towards the rock's higher part),
at most ``slip_retries`` times; then the target ends ``"slipped"``. A slide against the previous
one means the rock's top lies between the two points tried: the step halves from then on (a
bisection, instead of going back to the point already tried).

A slip judged on a drop that read as a break (the tool fell as the force went) is kept as
:attr:`SlipWatch.break_like_t`: when the re-approach then finds no rock down to the floor, the
rock is gone, and the drop was its break after all (a rock the tool slid off is still there);
the next contact the rock holds (the hammer running) clears it, an air contact does not.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from breaker.errors import require_number


@dataclass(frozen=True)
class SlipLimits:
    """The thresholds of the slip evidence (``SequenceConfig.slip_*``).

    Attributes:
        lateral_m: Sideways motion from the contact point, with the rock pushing back, that is a
            slip (m).
        lost_s: How long the force may stay dropped without the tool going down (s).
        tilt_ratio: Horizontal over vertical estimated force that is a slip (1).
        tilt_s: How long the tilt must last (s).
        min_force_n: Vertical estimated force above which the tilt is judged (N).
        recent_m: Sideways motion over ``window_s`` with the rock pushing back, ending
            ``lag_s`` before the force dropped, that makes the drop a slide off the rock, not a
            break (m).
        window_s: That window (s).
        lag_s: The time before the drop left out (s): the detection's delay, in which a break's
            fall already moves the tool.
        slide_slope: The sideways motion of ``lateral_m`` is a slide only with the tool gone down
            by at least this fraction of it since the contact (1; 0.1: a face of 6 deg): the
            tool slides down a face, a tool drifting sideways over a flat top does not go down.
        turn_ratio: Change of the estimated force's horizontal-over-vertical ratio (a vector, x
            and y) from its value over the first ``window_s`` of established pushing, averaged
            over the ``lag_s`` before the left-out delay, that makes a drop a slide off (1).
    """

    lateral_m: float
    lost_s: float
    tilt_ratio: float
    tilt_s: float
    min_force_n: float
    recent_m: float = 0.01
    window_s: float = 0.3
    lag_s: float = 0.1
    turn_ratio: float = 0.15
    slide_slope: float = 0.1

    def __post_init__(self) -> None:
        for name in ("lateral_m", "lost_s", "tilt_ratio", "tilt_s", "recent_m", "window_s", "lag_s", "turn_ratio"):
            require_number(f"SlipLimits.{name}", getattr(self, name), lambda v: v > 0.0, "finite and positive")
        for name in ("min_force_n", "slide_slope"):
            require_number(f"SlipLimits.{name}", getattr(self, name), lambda v: v >= 0.0, "finite and non-negative")


class SlipWatch:
    """The slip evidence of one target and its re-approaches.

    Attributes:
        slips: Slips declared for this target.
        pending: A re-approach is due after the retract.
        slid: The current contact ended in a slip (the stop and the retract then go straight
            up from where the tool is: back over the rock's flank could hit it).
        shift: Horizontal shift of the re-approach point from the cell's travel point (m).
        reason: Words for the last slip.
        break_like_t: Time of the last slip's drop when the tool fell with the force, as in a
            break (s), until the rock holds the tool again (the next hammering); None otherwise.
    """

    def __init__(self) -> None:
        self.slips = 0
        self.pending = False
        self.shift = np.zeros(2)
        self.reason = ""
        self.slid = False
        self.break_like_t: float | None = None
        self._xy0 = np.zeros(2)
        self._z0 = 0.0
        self._held = False
        self._recent: deque[tuple[float, float, float, float, float]] = deque()
        self._base: np.ndarray | None = None
        self._base_rows: list[np.ndarray] = []
        self._push_t0: float | None = None
        self._lost_since: float | None = None
        self._tilt_since: float | None = None
        self._dir = np.zeros(2)
        self._last_dir = np.zeros(2)
        self._step_scale = 1.0
        self.moving_over = False

    def start(self, tool: np.ndarray) -> None:
        """Contact declared with the tool tip at ``tool`` (m): watch from here."""
        self._xy0 = np.array(tool[:2], dtype=float)
        self._z0 = float(tool[2])
        self._held = False
        self._recent.clear()
        self._base = None
        self._base_rows = []
        self._push_t0 = None
        self.slid = False
        self._lost_since = None
        self._tilt_since = None
        self.pending = False
        self.moving_over = False

    def lateral(self, tool: np.ndarray) -> np.ndarray:
        """The tool's sideways displacement from the contact point (m, x and y)."""
        return np.asarray(tool[:2], dtype=float) - self._xy0

    def update(
        self, t: float, tool: np.ndarray, force: np.ndarray, pushing: bool, dropped: bool, falling: bool,
        limits: SlipLimits, lifted: bool = False,
    ) -> str | None:
        """One cycle of hammering; the reason of a slip, or None.

        Args:
            t: Time (s).
            tool: Measured tool tip (m).
            force: The tared force estimate (N, x y z first).
            pushing: The rock pushes back as hard as the hammering needs (the fast estimate at
                the established feed force, or above the contact threshold before).
            dropped: The fast estimate is below the break threshold.
            falling: The tool goes down (the break's motion evidence).
            limits: The thresholds.
            lifted: The tool is above the height the rock held it at (a bounce, no slip).
        """
        if not self._held:
            # the rock holds the tool (the hammer runs): the last slide's drop was no break. Not
            # at the detection: an air contact withdrawn before the re-approach reaches the floor
            # (thesis plant, x88_540r campaign run 10) says nothing about the rock
            self._held = True
            self.break_like_t = None
        d = self.lateral(tool)
        dist = math.hypot(float(d[0]), float(d[1]))
        if pushing and dist > limits.lateral_m and self._z0 - float(tool[2]) >= limits.slide_slope * dist:
            if falling:
                # going down as a break's fall does, the filtered force still reading the load:
                # the re-approach tells (x88_540r campaign run 23: the break's lunge, 4 cm sideways)
                self.break_like_t = t
            return self._slip(d, f"the tool slid {dist:.3f} m sideways and {self._z0 - float(tool[2]):.3f} m down on the rock")
        recent = self._recent
        fz_now = float(force[2])
        if pushing:
            ratio = np.asarray(force[:2], dtype=float) / max(fz_now, limits.min_force_n)
            recent.append((t, float(tool[0]), float(tool[1]), float(ratio[0]), float(ratio[1])))
            while len(recent) > 2 and t - recent[1][0] >= limits.window_s + limits.lag_s:
                recent.popleft()
            self._baseline(t, ratio, limits)
        elif dropped and falling:
            # the force went and the tool goes down: a break, unless it was sliding before (the
            # last lag_s with the rock still pushing are left out: a break's fall starts there)
            before = [r for r in recent if r[0] <= t - limits.lag_s]
            if len(before) < 2:
                return None
            (_, x0, y0, *_), (_, x1, y1, *_) = before[0], before[-1]
            moved = math.hypot(x1 - x0, y1 - y0)
            if moved > limits.recent_m:
                self.break_like_t = t
                return self._slip(np.array([x1 - x0, y1 - y0]),
                                  f"the tool slid {moved:.3f} m sideways just before the force dropped: off the rock")
            if self._base is not None:
                last = [r for r in before if r[0] >= before[-1][0] - limits.lag_s]
                tilt = np.array([[r[3], r[4]] for r in last]).mean(axis=0) - self._base
                turn = math.hypot(float(tilt[0]), float(tilt[1]))
                if turn > limits.turn_ratio:
                    # the rock pushed the tool outwards before it lost it: the slide went that way
                    self.break_like_t = t
                    return self._slip(tilt, f"the force turned {turn:.2f} sideways (of its vertical part) before it dropped: "
                                            "slid off the rock")
        if dropped and not falling and not lifted:
            if self._lost_since is None:
                self._lost_since = t
            if t - self._lost_since >= limits.lost_s:
                return self._slip(d, "the rock stopped pushing back and the tool did not go down: beside the rock")
        else:
            self._lost_since = None
        fxy = np.asarray(force[:2], dtype=float)
        fz = float(force[2])
        side = math.hypot(float(fxy[0]), float(fxy[1]))
        if dropped or fz <= limits.min_force_n or side <= limits.tilt_ratio * fz:
            self._tilt_since = None
            return None
        if self._tilt_since is None:
            self._tilt_since = t
        if t - self._tilt_since >= limits.tilt_s and self._slid_along(d, dist, float(tool[2]), fxy, limits):
            # the rock pushes the tool outwards: the slide goes along the horizontal force
            return self._slip(fxy, f"the force tilted {math.degrees(math.atan2(side, fz)):.0f} deg from vertical")
        return None

    def _slid_along(self, d: np.ndarray, dist: float, z: float, fxy: np.ndarray, limits: SlipLimits) -> bool:
        """Whether the tool moved with a tilted force as a slide down a face does: at least
        ``recent_m`` sideways from the contact point, along the force's horizontal part, and down
        by ``slide_slope`` times that. The estimate's sideways part is only as good as the model
        (wrong masses, a far reach near a joint limit read 20-30 deg on a flat rock pushing
        straight up: mc_compact campaign run 38); the tool's motion is measured."""
        n = float(np.linalg.norm(fxy))
        along = float(d @ fxy) / n if n > 0.0 else 0.0
        return along >= limits.recent_m and self._z0 - z >= limits.slide_slope * dist

    def _baseline(self, t: float, ratio: np.ndarray, limits: SlipLimits) -> None:
        """The force direction of the established contact: the mean ratio over its first window."""
        if self._base is not None:
            return
        if self._push_t0 is None:
            self._push_t0 = t
        self._base_rows.append(ratio)
        if t - self._push_t0 >= limits.window_s:
            self._base = np.mean(self._base_rows, axis=0)
            self._base_rows = []

    def _slip(self, direction: np.ndarray, reason: str) -> str:
        self.slips += 1
        self.slid = True
        n = float(np.linalg.norm(direction))
        self._dir = direction / n if n > 1e-9 else np.zeros(2)
        self.reason = reason
        return reason

    def plan_retry(self, retries: int, shift_m: float, limit_m: float) -> bool:
        """After a slip: whether to re-approach (then :attr:`shift` moves ``shift_m`` against the
        slide, halved for good once a slide reverses the previous one, at most ``limit_m`` from
        the cell's travel point in all)."""
        if self.slips > retries:
            self.pending = False
            return False
        if float(self._dir @ self._last_dir) < 0.0:
            self._step_scale *= 0.5  # slid back the other way: the top is between the two points
        self._last_dir = self._dir.copy()
        shift = self.shift - self._step_scale * shift_m * self._dir
        n = float(np.linalg.norm(shift))
        self.shift = shift * (limit_m / n) if n > limit_m else shift
        self.pending = True
        return True

    def retract_goal(self, cell_x: np.ndarray, x0: np.ndarray) -> np.ndarray:
        """Where the retract goes: the travel point the tool came down from, or, after a slip,
        straight up from where the tool is (m, rad)."""
        if not self.slid:
            return self.approach_point(cell_x)
        return np.array([float(x0[0]), float(x0[1]), float(cell_x[2]), float(cell_x[3])])

    def approach_point(self, cell_x: np.ndarray) -> np.ndarray:
        """The travel point of the re-approach: the cell's, shifted (m, rad)."""
        out = np.array(cell_x, dtype=float)
        out[:2] += self.shift
        return out
