"""The autopilot behind the operator page: each automatic target waits for the operator's approval.

:class:`AutopilotRunner` runs :func:`~breaker.runs.autopilot.run_autopilot` in its own thread.
Every scan is drawn in the 3-D view (the point cloud and the detections, see
:mod:`breaker.viz.perception_view`); every target the autopilot chooses becomes a *pending
decision* with a one-time ticket, and the boom does not move until the page approves it
(``POST /api/autopilot/approve``) or skips it (``/skip``). A ticket is spent by its first use:
a replayed request finds no decision to make and is refused. STOP ends the attempt under way
at the next control cycle (valves neutral, hammer off) and the autopilot with it.

Given the operator session, the runner drives the session's plant (the simulator or the CAN
driver) through the session's control loop (:meth:`~breaker.web.session.Session.run_attempt`):
one machine, one loop, one STOP. A simulated session plant is given the autopilot world's rocks
(:class:`~breaker.runs.autopilot.PileWorld`: the pile and what breaks and slides do to it).
Without a session it drives a simulator of the pile of its own.
"""

from __future__ import annotations

import hmac
import logging
import math
import secrets
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from breaker.control.sequence import BreakingSequence
from breaker.errors import BreakerError, InvalidParameter, SessionError
from breaker.model import Boom, Site
from breaker.perception import PointCloud, Scene, Track
from breaker.plants.plant import Plant
from breaker.plants.sim import ConvexRock
from breaker.runs.autopilot import (
    APPROVE,
    SKIP,
    STOP,
    AutopilotConfig,
    AutopilotResult,
    PileWorld,
    Proposal,
    Scanner,
    run_autopilot,
    session_report,
)
from breaker.runs.autopilot_attempt import plant_q
from breaker.viz import Preview
from breaker.viz.perception_view import DetectionMark, show_cloud, show_detections
from breaker.web.live_view import LiveView
from breaker.web.session_attempts import AttemptServing

log = logging.getLogger(__name__)

#: Control cycles between two boom poses offered to the 3-D view during an attempt.
VIEW_EVERY = 10


@dataclass
class _Pending:
    proposal: Proposal
    ticket: str
    answer: str | None = None


class AutopilotRunner:
    """The autopilot in a background thread, with the operator's approval of each target.

    A context manager: leaving it stops the autopilot (the boom holds) and joins its thread.

    Args:
        boom: The controller's boom.
        site: The site (with its depth sensor).
        rocks: The pile's true rocks, or the world holding them.
        sensor: The depth sensor.
        config: Autopilot settings; approval is always required here.
        preview: The 3-D view to draw scans, detections and the boom into, or None.
        seed: Seed of the simulator runs, fragments and slides.
        speed: Without a session: simulated seconds per wall second during attempts; 0 as
            fast as possible (a session paces its own loop).
        session: The operator session whose plant the attempts drive, or None for a simulator
            of the pile of the runner's own.
    """

    def __init__(
        self,
        boom: Boom,
        site: Site,
        rocks: Sequence[ConvexRock] | PileWorld,
        sensor: Scanner,
        *,
        config: AutopilotConfig | None = None,
        preview: Preview | None = None,
        seed: int = 0,
        speed: float = 0.0,
        session: AttemptServing | None = None,
    ):
        if not (np.isfinite(speed) and speed >= 0.0):
            raise InvalidParameter("AutopilotRunner.speed", speed, "a finite number >= 0 (0: as fast as possible)")
        self.boom, self.site, self.sensor, self.seed, self.speed = boom, site, sensor, seed, float(speed)
        self.config = replace(AutopilotConfig() if config is None else config, require_approval=True)
        self.rocks = rocks
        self.session = session
        self.preview = preview
        self._cond = threading.Condition()
        self._stop = threading.Event()
        self._pending: _Pending | None = None
        self._spent: set[str] = set()
        self._state = "starting"
        self._moving = False
        self._scan: dict[str, Any] = {}
        self._decisions: list[dict[str, Any]] = []
        self._marks: list[DetectionMark] = []
        self._target_point: np.ndarray | None = None
        self.result: AutopilotResult | None = None
        self.error: str | None = None
        self._view = None if preview is None else LiveView(
            preview, boom, None, min_force_n=0.05 * site.feed_force_n, on_error=lambda err: log.warning("view: %s", err),
        )
        self._thread = threading.Thread(target=self._run, name="breaker-autopilot", daemon=True)

    # ------------------------------------------------------------------ lifecycle
    def start(self) -> None:
        """Start the autopilot thread (it scans, then waits for the first decision)."""
        if not self._thread.is_alive() and self.result is None:
            self._thread.start()

    def stop(self, reason: str = "operator stop") -> None:
        """End the attempt under way at the next cycle (the boom holds) and the autopilot. Never waits."""
        self._stop.set()
        with self._cond:
            self._cond.notify_all()

    def close(self) -> None:
        """Stop and join the thread; close the view feed. Safe twice."""
        self.stop("autopilot closed")
        if self._thread.is_alive():
            self._thread.join(timeout=30.0)
        if self._view is not None:
            self._view.close()

    def __enter__(self) -> AutopilotRunner:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @property
    def moving(self) -> bool:
        """Whether an approved attempt is under way (the boom moves on its own)."""
        return self._moving and not self._stop.is_set()

    # ------------------------------------------------------------------ for the page
    def state(self) -> dict[str, Any]:
        """The page's view: state, the pending decision (with its ticket), the latest scan's
        detections, the decisions made, and the report when the autopilot ended."""
        with self._cond:
            p = self._pending
            pending = None
            if p is not None and p.answer is None:
                pending = {
                    "track": p.proposal.track, "ticket": p.ticket,
                    "point_m": [round(float(v), 4) for v in p.proposal.point.point_m],
                    "extents_m": [round(float(v), 4) for v in p.proposal.rock.extents_m],
                    "top_m": [round(float(v), 4) for v in p.proposal.rock.top_m],
                }
            return {
                "state": self._state, "moving": self.moving, "pending": pending, "scan": dict(self._scan),
                "decisions": list(self._decisions), "error": self.error,
                "report": None if self.result is None else session_report(self.result),
            }

    def decide(self, track: int, ticket: str, answer: str) -> None:
        """The operator's answer (approve or skip) to the pending target.

        Raises:
            SessionError: Nothing is pending, the ticket was already used (a replay) or is not
                the pending one's, or the track is not the pending one.
        """
        if answer not in (APPROVE, SKIP):
            raise SessionError(f"answer must be {APPROVE} or {SKIP}, got {answer!r}")
        given = str(ticket)[:128]
        with self._cond:
            if given in self._spent:
                raise SessionError("this decision was already made: a replayed request is refused")
            p = self._pending
            if p is None or p.answer is not None:
                raise SessionError("no target is waiting for a decision")
            if not hmac.compare_digest(given.encode("utf-8", "replace"), p.ticket.encode()):
                raise SessionError("wrong decision ticket: reload the page")
            if track != p.proposal.track:
                raise SessionError(f"rock {track} is not the target waiting (rock {p.proposal.track})")
            self._spent.add(p.ticket)
            p.answer = answer
            self._decisions.append({"track": track, "answer": answer, "time_s": p.proposal.time_s})
            self._cond.notify_all()

    # ------------------------------------------------------------------ the autopilot thread
    def _run(self) -> None:
        try:
            self.result = run_autopilot(
                self.boom, self.site, self.rocks, self.sensor, seed=self.seed, config=self.config,
                gate=self._gate, on_scan=self._on_scan, on_attempt=self._on_attempt, stop_event=self._stop,
                executor=None if self.session is None else self.session.executor(),
            )
            self._state = "stopped" if self._stop.is_set() else "done"
        except BreakerError as err:  # the autopilot's own refusals: the page shows them
            log.exception("autopilot failed")
            self.error, self._state = str(err), "failed"
        finally:
            self._moving = False

    def _gate(self, proposal: Proposal) -> str:
        pending = _Pending(proposal, secrets.token_urlsafe(24))
        self._target_point = np.asarray(proposal.point.point_m, float)
        self._redraw(proposal.track, "pending")
        with self._cond:
            self._pending, self._state = pending, "waiting for approval"
            while pending.answer is None and not self._stop.is_set():
                self._cond.wait(timeout=0.2)
            answer = STOP if self._stop.is_set() else pending.answer
            self._pending = None
            self._state = "moving" if answer == APPROVE else "scanning"
        return answer or STOP

    def _on_scan(self, cloud: PointCloud, scene: Scene | None, tracks: Sequence[Track]) -> None:
        skipped = {d["track"] for d in self._decisions if d["answer"] == SKIP}
        marks = [] if scene is None else _marks(tracks, skipped, self.site.grid_top_z_m)
        self._moving = False
        with self._cond:
            self._state = "scanning"
            self._scan = {
                "time_s": cloud.time_s, "points": len(cloud.points), "usable": scene is not None,
                "rocks": [{"track": m.track, "status": m.status, "extents_m": [round(v, 4) for v in m.extents_m],
                           "point_m": None if m.point_m is None else [round(float(v), 4) for v in m.point_m]}
                          for m in marks],
            }
        self._marks = marks
        if self.preview is not None:
            try:
                show_cloud(self.preview, cloud.points)
                show_detections(self.preview, marks)
            except BreakerError as err:
                log.warning("3-D view: %s", err)

    def _redraw(self, track: int | None, status: str) -> None:
        """The latest scan's marks again, ``track``'s with ``status``."""
        if self.preview is None:
            return
        marks = [replace(m, status=status, point_m=self._target_point) if m.track == track else m for m in self._marks]
        try:
            show_detections(self.preview, marks)
        except BreakerError as err:
            log.warning("3-D view: %s", err)

    def _on_attempt(self, plant: Plant, seq: BreakingSequence) -> Callable[[], None]:
        self._moving = True
        track = next((d["track"] for d in reversed(self._decisions) if d["answer"] == APPROVE), None)
        self._redraw(track, "target")  # the approved target drawn as such
        count = [0]
        wall0, plant0 = time.monotonic(), plant.read().time
        own = self.session is None  # a session paces its own loop

        def hook() -> None:
            count[0] += 1
            if count[0] % VIEW_EVERY:
                return
            if self._view is not None:
                self._view.offer(plant_q(plant), None)
            if own and self.speed > 0.0:  # pacing: simulated time no faster than speed x wall time
                ahead = (plant.read().time - plant0) / self.speed - (time.monotonic() - wall0)
                if ahead > 0.0:
                    self._stop.wait(min(ahead, 0.5))

        return hook


def _marks(tracks: Sequence[Track], skipped: set[int], grid_z: float) -> list[DetectionMark]:
    """The 3-D view's marks of the live tracks: passes the grid, too big, or skipped by the operator."""
    out = []
    for tr in tracks:
        r = tr.rock
        bp = r.breaking_point
        status = "passes" if r.passes else ("skipped" if tr.id in skipped else "too_big")
        ext = (float(r.extents_m[0]), float(r.extents_m[1]), float(r.extents_m[2]))
        xy = r.surface_m[:, :2] - r.surface_m[:, :2].mean(axis=0) if len(r.surface_m) >= 2 else np.eye(2)
        _, vecs = np.linalg.eigh(xy.T @ xy)
        yaw = math.atan2(float(vecs[1, 1]), float(vecs[0, 1]))  # the longest principal axis
        out.append(DetectionMark(tr.id, np.asarray(r.centroid_m, float), ext,
                                 None if bp is None else np.asarray(bp.point_m, float), status, yaw, grid_z))
    return out
