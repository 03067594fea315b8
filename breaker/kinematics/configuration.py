"""What IK tasks and limits read: the boom's kinematics evaluated at one joint configuration."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from breaker.errors import InvalidParameter
from breaker.kinematics.stroke_map import StrokeMap
from breaker.model import Boom

_WORLD = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
_NO_JACOBIAN = np.empty((0, 0))
_NO_JACOBIAN.setflags(write=False)


class Configuration:
    """The boom's tool kinematics, strokes and J_c at ``q`` (computed once per IK step).

    One Pinocchio call (the tool frame Jacobian, which also runs the forward kinematics), the
    tool frame's placement, and the exact stroke map. Arrays are owned by this object; do not
    modify them.

    Args:
        boom: The boom.
        q: Joint positions (rad).
        stroke_map: A reusable :class:`StrokeMap` of ``boom`` (built if not given).
        data: A Pinocchio data object of ``boom.model`` to compute in (built if not given).
        jacobians: False computes only ``tool_position``, ``tool_axis`` and ``strokes`` (the
            Jacobians are then empty arrays): what an exact limit check needs.

    Raises:
        ValueError: ``q`` has the wrong shape.

    Attributes:
        q: Joint positions (rad), shape (n,).
        tool_position: Tool tip in the base frame (m), shape (3,).
        tool_axis: Unit tool axis in the base frame, shape (3,).
        J_tool: Linear tool tip Jacobian, base-frame axes (m/rad), shape (3, n).
        J_rot: Angular tool Jacobian, base-frame axes (1), shape (3, n).
        strokes: Actuator strokes c (m or rad), shape (m,).
        J_c: Actuator Jacobian, shape (m, n).
    """

    __slots__ = ("J_c", "J_rot", "J_tool", "q", "strokes", "tool_axis", "tool_position")

    def __init__(
        self,
        boom: Boom,
        q: np.ndarray,
        stroke_map: StrokeMap | None = None,
        data: pin.Data | None = None,
        jacobians: bool = True,
    ):
        q = np.array(q, dtype=float)
        if q.shape != (boom.nq,):
            raise InvalidParameter("q", q.shape, f"shape ({boom.nq},): one position per joint (rad)")
        self.q: np.ndarray = q
        model = boom.model
        data = model.createData() if data is None else data
        smap = StrokeMap(boom) if stroke_map is None else stroke_map
        if jacobians:
            j6 = pin.computeFrameJacobian(model, data, q, boom.tool_frame, _WORLD)
            self.J_tool: np.ndarray = j6[:3]
            self.J_rot: np.ndarray = j6[3:]
            self.strokes, self.J_c = smap.strokes_and_jacobian(q)
        else:
            pin.forwardKinematics(model, data, q)
            self.J_tool = self.J_rot = self.J_c = _NO_JACOBIAN
            self.strokes = smap.strokes(q)
        # views of the tool frame's homogeneous matrix, a fresh array: no further copies
        T = pin.updateFramePlacement(model, data, boom.tool_frame).homogeneous
        self.tool_position: np.ndarray = T[:3, 3]
        axis = smap.tool_axis_column
        self.tool_axis: np.ndarray = T[:3, axis] if axis >= 0 else T[:3, :3] @ smap.tool_axis_local
