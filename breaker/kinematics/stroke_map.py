"""Exact actuator strokes and their Jacobian J_c, fast where the geometry allows it."""

from __future__ import annotations

import numpy as np

from breaker.model import Boom


class StrokeMap:
    """Strokes ``c(q)`` and ``J_c(q)`` of a boom's actuators (m for cylinders, rad for motors).

    The boom's fast exact strokes (law of cosines for cylinders spanning one joint, eye frames
    otherwise) evaluated on Pinocchio data of its own, so the IK never disturbs ``boom.data``;
    plus the tool-axis constants :class:`Configuration` needs.

    Args:
        boom: The boom.
    """

    def __init__(self, boom: Boom):
        self.boom = boom
        self.n_actuators = len(boom.actuators)
        self._data = boom.model.createData()
        #: The tool axis in the tool frame, and its column index if it is a unit basis vector
        #: (else -1): the per-boom constants :class:`Configuration` needs besides the strokes.
        self.tool_axis_local = np.asarray(boom.description.tool_axis, dtype=float)
        unit = np.flatnonzero(np.abs(self.tool_axis_local) == 1.0)
        basis = (
            unit.size == 1
            and self.tool_axis_local[unit[0]] == 1.0
            and np.count_nonzero(self.tool_axis_local) == 1
        )
        self.tool_axis_column = int(unit[0]) if basis else -1

    def strokes(self, q: np.ndarray) -> np.ndarray:
        """Strokes at ``q``, shape (m,) (:meth:`Boom.strokes_closed_form` on this map's data)."""
        return self.boom.strokes_closed_form(q, self._data)

    def strokes_and_jacobian(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Strokes, shape (m,), and J_c with ``c_dot = J_c q_dot``, shape (m, n), at ``q``
        (:meth:`Boom.strokes_and_jacobian` on this map's data)."""
        return self.boom.strokes_and_jacobian(q, self._data)
