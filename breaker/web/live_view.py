"""The session's live 3-D view, drawn on its own thread so the control loop never waits on it.

A meshcat update is a round trip to the meshcat server, which is slow while a browser renders
the scene (tens of milliseconds, hundreds at times). Drawn on the control loop's thread it
delayed the next cycle, so a STOP waited for it. Here the loop thread only gathers what changed
(pose, force, rocks, paths; cheap) and hands the newest frame over; a frame the view thread had
no time for is replaced by the next one.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from breaker.model import Boom
from breaker.viz import Preview

log = logging.getLogger(__name__)


@dataclass
class _Frame:
    q: np.ndarray
    tip: np.ndarray
    force: np.ndarray
    rocks: list[tuple[np.ndarray, float]] | None = None
    paths: dict[str, np.ndarray] = field(default_factory=dict)


class LiveView:
    """Feeds a :class:`~breaker.viz.Preview` from the control loop, drawing on its own thread.

    A context manager; :meth:`close` stops the thread (safe twice), not the preview.

    Args:
        preview: The preview to draw into.
        boom: The boom (tool position from the joint angles).
        backend: The sequence; its optional ``rocks()`` and ``paths()`` are drawn too.
        min_force_n: Forces below this are not drawn (N).
        on_error: Called with the error when drawing fails (the view then stops).
    """

    def __init__(
        self,
        preview: Preview,
        boom: Boom,
        backend: Any,
        *,
        min_force_n: float,
        on_error: Callable[[Exception], None],
    ):
        self.preview = preview
        self.boom = boom
        self.backend = backend
        self.min_force_n = float(min_force_n)
        self.on_error = on_error
        self.ok = True
        self._rocks_drawn = -1
        self._paths_drawn: dict[str, tuple[int, tuple[float, ...]]] = {}
        self._pending: _Frame | None = None
        self._cond = threading.Condition()
        self._quit = False
        self._thread = threading.Thread(target=self._draw_loop, name="breaker-view", daemon=True)
        self._thread.start()

    def offer(self, q: np.ndarray, force: np.ndarray | None) -> None:
        """This cycle's state (loop thread): gathered now, drawn by the view thread."""
        if not self.ok:
            return
        q = np.array(q, dtype=float)
        frame = _Frame(q, self.boom.tool_position(q), np.zeros(3) if force is None else np.array(force, dtype=float))
        rocks = getattr(self.backend, "rocks", None)
        if callable(rocks):
            drawn = rocks()
            if len(drawn) != self._rocks_drawn:
                frame.rocks = drawn
                self._rocks_drawn = len(drawn)
        paths = getattr(self.backend, "paths", None)
        if callable(paths):
            for name, points in paths().items():
                pts = np.array(points, dtype=float)
                key = (len(pts), tuple(pts[-1]) if len(pts) else ())
                if len(pts) >= 2 and self._paths_drawn.get(name) != key:
                    frame.paths[name] = pts
                    self._paths_drawn[name] = key
        with self._cond:
            old = self._pending
            if old is not None:  # not drawn yet: keep what it changed that this frame does not
                frame.rocks = frame.rocks if frame.rocks is not None else old.rocks
                frame.paths = {**old.paths, **frame.paths}
            self._pending = frame
            self._cond.notify()

    def _draw_loop(self) -> None:
        while True:
            with self._cond:
                while self._pending is None and not self._quit:
                    self._cond.wait()
                if self._quit:
                    return
                frame, self._pending = self._pending, None
            if frame is None:
                continue
            try:
                self._draw(frame)
            except Exception as err:  # the view is not worth the machine: drop it
                log.exception("preview update failed; the live 3-D view stops")
                self.ok = False
                self.on_error(err)
                return

    def _draw(self, frame: _Frame) -> None:
        p = self.preview
        p.set_q(frame.q)
        p.show_force(frame.tip, frame.force, min_force=self.min_force_n)
        if frame.rocks is not None:
            p.show_rocks(frame.rocks)
        for name, pts in frame.paths.items():
            p.show_path(name, pts)

    def close(self) -> None:
        """Stop the view thread (a draw under way finishes). Safe to call twice."""
        with self._cond:
            self._quit = True
            self._cond.notify()
        if self._thread.is_alive():
            self._thread.join(timeout=10.0)

    def __enter__(self) -> LiveView:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
