"""Exact actuator strokes and their Jacobian J_c, fast where the geometry allows it."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from breaker.model import Boom, Cylinder, RotaryMotor

_WORLD = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class StrokeMap:
    """Strokes ``c(q)`` and ``J_c(q)`` of a boom's actuators (m for cylinders, rad for motors).

    Cylinders that span exactly one joint (their :class:`~breaker.model.Triangle` is known) use
    the law of cosines (thesis Eq. 2.3); others use the eye frames' Pinocchio Jacobians. Both
    are exact; the results equal :meth:`Boom.strokes` and :meth:`Boom.actuator_jacobian`.

    Args:
        boom: The boom.
    """

    def __init__(self, boom: Boom):
        self.boom = boom
        self.n_actuators = len(boom.actuators)
        self._data = boom.model.createData()
        n = boom.nq
        self._tri: list[tuple[int, int, float, float, float]] = []  # row, col, offset, k, ab
        self._mot: list[tuple[int, int, float]] = []  # row, col, gear
        self._general: list[tuple[int, Cylinder]] = []
        for k, act in enumerate(boom.actuators):
            if isinstance(act, Cylinder) and act.triangle is not None:
                t = act.triangle
                self._tri.append(
                    (k, act.index, t.beta - t.alpha, t.a**2 + t.b**2 + t.dz**2, t.a * t.b)
                )
            elif isinstance(act, Cylinder):
                self._general.append((k, act))
            elif isinstance(act, RotaryMotor):
                self._mot.append((k, act.index, act.gear_ratio))
        self._jc_template = np.zeros((self.n_actuators, n))
        for k, i, gear in self._mot:
            self._jc_template[k, i] = gear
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
        """Strokes at ``q``, shape (m,)."""
        c = [0.0] * self.n_actuators
        qs = q.tolist()
        for k, i, off, kk, ab in self._tri:
            c[k] = math.sqrt(kk - 2.0 * ab * math.cos(qs[i] + off))
        for k, i, gear in self._mot:
            c[k] = gear * qs[i]
        if self._general:
            model, data = self.boom.model, self._data
            pin.framesForwardKinematics(model, data, q)
            for k, cyl in self._general:
                d = data.oMf[cyl.rod_frame].translation - data.oMf[cyl.base_frame].translation
                c[k] = float(np.linalg.norm(d))
        return np.array(c)

    def strokes_and_jacobian(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Strokes, shape (m,), and J_c with ``c_dot = J_c q_dot``, shape (m, n), at ``q``."""
        c = [0.0] * self.n_actuators
        jc = self._jc_template.copy()
        qs = q.tolist()
        for k, i, off, kk, ab in self._tri:
            ang = qs[i] + off
            ck = math.sqrt(kk - 2.0 * ab * math.cos(ang))
            c[k] = ck
            jc[k, i] = ab * math.sin(ang) / ck
        for k, i, gear in self._mot:
            c[k] = gear * qs[i]
        if self._general:
            model, data = self.boom.model, self._data
            pin.computeJointJacobians(model, data, q)
            pin.updateFramePlacements(model, data)
            for k, cyl in self._general:
                d = data.oMf[cyl.rod_frame].translation - data.oMf[cyl.base_frame].translation
                c[k] = float(np.linalg.norm(d))
                jr = pin.getFrameJacobian(model, data, cyl.rod_frame, _WORLD)[:3]
                jb = pin.getFrameJacobian(model, data, cyl.base_frame, _WORLD)[:3]
                jc[k] = (d / c[k]) @ (jr - jb)
        return np.array(c), jc
