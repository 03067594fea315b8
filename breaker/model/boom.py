"""The boom: its URDF loaded into Pinocchio, its names and limits, kinematics and dynamics.

The actuator (closed-chain) layer is in :mod:`breaker.model.actuator_space`, the per-cycle
update :meth:`Boom.state` in :mod:`breaker.model.boom_state`; both are base classes of
:class:`Boom`.

Joint vectors are in URDF order (``Boom.joint_names``), actuator vectors in the order of the
joints they drive (``Boom.actuator_names``). SI units and radians throughout; the base frame has
Z up and the grid top at Z = 0.
"""

from __future__ import annotations

import functools
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

from breaker.errors import InvalidParameter, ModelError, OutsideJointLimits
from breaker.model.actuator import Actuator, Cylinder, RotaryMotor, forces_for_torques
from breaker.model.boom_state import StateUpdate
from breaker.model.description import BoomDescription, read_description
from breaker.model.hydraulics import Hydraulics, read_hydraulics

_WORLD = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def _readonly(values: object) -> np.ndarray:
    array = np.array(values, dtype=float)
    array.setflags(write=False)
    return array


class Boom(StateUpdate):
    """A breaker boom built from a URDF with ``breaker:`` actuator metadata.

    Use :meth:`from_urdf` (or :func:`breaker.load_boom`). Everything is computed by Pinocchio's
    algorithms on the loaded model; the actuator layer adds the cylinder eyes as frames.
    """

    def __init__(self, description: BoomDescription):
        self.description = description
        try:
            self.model: pin.Model = pin.buildModelFromXML(description.xml)
        except Exception as err:  # Pinocchio raises plain RuntimeError / ValueError
            raise ModelError("urdf", description.path, f"Pinocchio cannot build it: {err}") from err
        self.name = description.name
        model = self.model
        self.joint_names: tuple[str, ...] = tuple(model.names[1:])
        if any(model.joints[j].nq != 1 for j in range(1, model.njoints)):
            raise ModelError(
                "robot", self.joint_names, "every joint must have one degree of freedom"
            )
        self.nq = int(model.nq)
        self.q_lower = _readonly(model.lowerPositionLimit)
        self.q_upper = _readonly(model.upperPositionLimit)
        self.v_max = _readonly(model.velocityLimit)
        self.effort_max = _readonly(model.effortLimit)
        self.tool_frame = self._frame_id(description.tool_link)
        self._tool_axis_local = np.array(description.tool_axis)
        self._pitch_joint = self._find_pitch_joint()
        self.actuators: tuple[Actuator, ...] = tuple(
            self._build_actuator(i, spec) for i, spec in enumerate(description.actuators)
        )
        self.actuator_names: tuple[str, ...] = tuple(a.name for a in self.actuators)
        self.cylinders: tuple[Cylinder, ...] = tuple(
            a for a in self.actuators if isinstance(a, Cylinder)
        )
        self.c_lower = _readonly([a.lower for a in self.actuators])
        self.c_upper = _readonly([a.upper for a in self.actuators])
        self.area_1 = _readonly([a.area_1 for a in self.actuators])
        self.area_2 = _readonly([a.area_2 for a in self.actuators])
        self._cyl = [(k, a) for k, a in enumerate(self.actuators) if isinstance(a, Cylinder)]
        self._mot = [(k, a) for k, a in enumerate(self.actuators) if isinstance(a, RotaryMotor)]
        self.data: pin.Data = model.createData()
        self._pitch_col = int(model.joints[self._pitch_joint].idx_v)
        self._init_stroke_constants()
        self._init_state_constants()
        self._set_pitch_ref(0.0)
        self._set_pitch_ref(self.state(self.neutral()).pitch)
        self._check_stroke_range()

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_urdf(cls, path: str | Path) -> Boom:
        """Load and validate a boom from a URDF file.

        Raises:
            ModelError: The file is missing or invalid; the message names element and value.
        """
        return cls(read_description(path))

    @classmethod
    def from_xml(cls, xml: str) -> Boom:
        """Load and validate a boom from URDF text.

        Raises:
            ModelError: The text is not a valid boom description.
        """
        return cls(read_description(xml, is_xml=True))

    @functools.cached_property
    def hydraulics(self) -> Hydraulics:
        """The boom's hydraulic parameters (its URDF's ``<breaker:hydraulics>``), read once.

        Raises:
            ModelError: The URDF lacks the hydraulic elements or they are invalid.
        """
        return read_hydraulics(self.description)

    def _frame_id(self, name: str) -> int:
        fid = self.model.getFrameId(name)
        if fid >= self.model.nframes:
            raise ModelError("frame", name, "is not in the Pinocchio model")
        return int(fid)

    def _joint_axis(self, j: int) -> np.ndarray:
        jm = self.model.joints[j]
        short = jm.shortname()
        if (
            short.startswith("JointModelR")
            and short[-1] in "XYZ"
            and len(short) == len("JointModelRX")
        ):
            axis = np.zeros(3)
            axis["XYZ".index(short[-1])] = 1.0
            return axis
        if short == "JointModelRevoluteUnaligned":
            return np.array(jm.extract().axis, dtype=float)
        raise ModelError(
            f"joint '{self.model.names[j]}'", short, "only revolute joints are supported"
        )

    def _find_pitch_joint(self) -> int:
        """The first joint whose axis is horizontal at the neutral posture: the boom's lift.

        The pitch is measured about it, in the vertical plane it is normal to.
        """
        data = self.model.createData()
        pin.forwardKinematics(self.model, data, pin.neutral(self.model))
        for j in range(1, self.model.njoints):
            axis = data.oMi[j].rotation @ self._joint_axis(j)
            if abs(axis[2]) < 1e-6:
                return j
        raise ModelError(
            "robot", self.joint_names, "needs a joint with a horizontal axis (the boom's lift)"
        )

    # ------------------------------------------------------------------ joints
    def neutral(self) -> np.ndarray:
        """Mid-range joint positions (rad)."""
        mid: np.ndarray = 0.5 * (self.q_lower + self.q_upper)
        return mid

    def check_joint_limits(self, q: np.ndarray, tol: float = 0.0) -> None:
        """Raise if any joint is outside its limits by more than ``tol`` (rad).

        Raises:
            OutsideJointLimits: Names the joint, the value and the range.
        """
        q = np.asarray(q, dtype=float)
        bad = np.flatnonzero((q < self.q_lower - tol) | (q > self.q_upper + tol))
        if bad.size:
            i = int(bad[0])
            raise OutsideJointLimits(self.joint_names[i], q[i], self.q_lower[i], self.q_upper[i])

    def _q(self, q: np.ndarray) -> np.ndarray:
        q = np.asarray(q, dtype=float)
        if q.shape != (self.nq,):
            raise InvalidParameter("q", q.shape, f"shape ({self.nq},): one position per joint (rad)")
        return q

    # ------------------------------------------------------------------ kinematics
    def tool_position(self, q: np.ndarray) -> np.ndarray:
        """Tool tip position in the base frame (m), shape (3,)."""
        # the joints' placements and the tool frame's alone (not every frame's): the same products
        pin.forwardKinematics(self.model, self.data, self._q(q))
        p: np.ndarray = pin.updateFramePlacement(self.model, self.data, self.tool_frame).translation.copy()
        return p

    def tool_pose(self, q: np.ndarray) -> pin.SE3:
        """Tool frame placement ``T_base_tool``."""
        pin.framesForwardKinematics(self.model, self.data, self._q(q))
        return self.data.oMf[self.tool_frame].copy()

    def tool_axis(self, q: np.ndarray) -> np.ndarray:
        """Unit tool axis in the base frame, shape (3,); (0, 0, -1) is vertical, down."""
        return np.asarray(self.tool_pose(q).rotation @ self._tool_axis_local)

    def tool_jacobian(self, q: np.ndarray) -> np.ndarray:
        """Linear Jacobian of the tool tip in base-frame axes (m/rad), shape (3, n)."""
        q = self._q(q)
        return np.asarray(
            pin.computeFrameJacobian(self.model, self.data, q, self.tool_frame, _WORLD).reshape(
                6, self.nq
            )[:3]
        )

    def tool_frame_jacobian(self, q: np.ndarray) -> np.ndarray:
        """Full 6 x n tool frame Jacobian (linear; angular), base-frame axes."""
        q = self._q(q)
        return np.asarray(
            pin.computeFrameJacobian(self.model, self.data, q, self.tool_frame, _WORLD).reshape(
                6, self.nq
            )
        )

    # ------------------------------------------------------------------ dynamics
    def gravity(self, q: np.ndarray) -> np.ndarray:
        """Gravity torques G(q) (N m) that hold the boom still, shape (n,)."""
        return np.asarray(pin.computeGeneralizedGravity(self.model, self.data, self._q(q))).copy()

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """Joint-space inertia matrix M(q) (kg m^2), symmetric, shape (n, n)."""
        m = np.asarray(pin.crba(self.model, self.data, self._q(q)))
        full: np.ndarray = np.triu(m) + np.triu(m, 1).T
        return full

    def rnea(self, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """Inverse dynamics tau = M a + C v + G (N m)."""
        return np.asarray(
            pin.rnea(self.model, self.data, self._q(q), np.asarray(v, float), np.asarray(a, float))
        ).copy()

    def nle(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Nonlinear effects C(q, v) v + G(q) (N m)."""
        return np.asarray(
            pin.nonLinearEffects(self.model, self.data, self._q(q), np.asarray(v, float))
        ).copy()

    def coriolis_matrix(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """Coriolis matrix C(q, v) with C v the Coriolis and centrifugal torques."""
        return np.asarray(
            pin.computeCoriolisMatrix(self.model, self.data, self._q(q), np.asarray(v, float))
        ).copy()

    def aba(self, q: np.ndarray, v: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Forward dynamics: joint accelerations (rad/s^2) under torques ``tau`` (N m)."""
        return np.asarray(
            pin.aba(self.model, self.data, self._q(q), np.asarray(v, float), np.asarray(tau, float))
        ).copy()

    def summary(self, q: np.ndarray | None = None) -> dict[str, Any]:
        """A plain-data summary of the boom (for ``breaker info`` and ``make demo``)."""
        q = self.neutral() if q is None else self._q(q)
        s = self.state(q)
        f_hold = forces_for_torques(s.J_c, s.gravity)
        total_mass = float(sum(inert.mass for inert in self.model.inertias[1:]))
        return {
            "name": self.name,
            "path": self.description.path,
            "mass_kg": total_mass,
            "joints": [
                {
                    "name": n,
                    "lower_rad": float(lo),
                    "upper_rad": float(hi),
                    "velocity_rad_s": float(v),
                }
                for n, lo, hi, v in zip(
                    self.joint_names, self.q_lower, self.q_upper, self.v_max, strict=True
                )
            ],
            "actuators": [
                {
                    "name": a.name,
                    "kind": a.kind,
                    "joint": a.joint,
                    "stroke_min": a.lower,
                    "stroke_max": a.upper,
                    "area_1_m2": float(self.area_1[k]),
                    "area_2_m2": float(self.area_2[k]),
                }
                for k, a in enumerate(self.actuators)
            ],
            "posture": {
                "q_rad": s.q.tolist(),
                "tool_position_m": s.tool_position.tolist(),
                "tool_pitch_rad": s.pitch,
                "strokes": s.strokes.tolist(),
                "gravity_torque_nm": s.gravity.tolist(),
                "holding_force": f_hold.tolist(),
            },
        }

    def __repr__(self) -> str:
        return f"Boom({self.name!r}, joints={list(self.joint_names)}, actuators={list(self.actuator_names)})"
