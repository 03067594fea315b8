"""The boom: its URDF loaded into Pinocchio, plus the actuator (closed-chain) layer.

Joint vectors are in URDF order (``Boom.joint_names``), actuator vectors in the order of the
joints they drive (``Boom.actuator_names``). SI units and radians throughout; the base frame has
Z up and the grid top at Z = 0.
"""

from __future__ import annotations

import functools
import math
from pathlib import Path
from typing import Any, NamedTuple

import numpy as np
import pinocchio as pin

from breaker.errors import InvalidParameter, ModelError, OutsideJointLimits
from breaker.model.actuator import (
    Actuator,
    CosineLaw,
    Cylinder,
    RotaryMotor,
    Triangle,
    cosine_strokes,
    piston_forces,
    piston_pressures,
)
from breaker.model.description import ActuatorSpec, BoomDescription, read_description
from breaker.model.hydraulics import Hydraulics, read_hydraulics

_WORLD = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
_TWO_PI = 2.0 * math.pi


def _readonly(values: object) -> np.ndarray:
    array = np.array(values, dtype=float)
    array.setflags(write=False)
    return array


class BoomState(NamedTuple):
    """The model evaluated at one joint configuration (one control cycle's worth).

    Attributes:
        q: Joint positions (rad).
        tool_position: Tool tip in the base frame (m), shape (3,).
        tool_rotation: Tool frame orientation in the base frame, shape (3, 3).
        tool_axis: Unit tool axis in the base frame, shape (3,).
        pitch: Tool pitch phi in the boom plane (rad); -pi is vertical, pointing down. Measured
            about the lift joint's axis, unwrapped to within pi of its mid-range value.
        J_tool: Linear tool-tip Jacobian, world-aligned (m/rad), shape (3, n).
        J_task: Task Jacobian of (x, y, z, pitch), shape (4, n).
        gravity: Gravity torques G(q) (N m), shape (n,).
        mass_matrix: Joint-space inertia M(q), shape (n, n).
        strokes: Actuator strokes c (m or rad), shape (m,).
        J_c: Actuator Jacobian, c_dot = J_c q_dot, shape (m, n).
    """

    q: np.ndarray
    tool_position: np.ndarray
    tool_rotation: np.ndarray
    tool_axis: np.ndarray
    pitch: float
    J_tool: np.ndarray
    J_task: np.ndarray
    gravity: np.ndarray
    mass_matrix: np.ndarray
    strokes: np.ndarray
    J_c: np.ndarray


class Boom:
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
        self._init_fast_path()
        self._pitch_ref = 0.0
        self._pitch_ref = self.state(self.neutral()).pitch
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

    def _build_actuator(self, k: int, spec: ActuatorSpec) -> Actuator:
        j = self.model.getJointId(spec.joint)
        index = int(self.model.joints[j].idx_q)
        lo, hi = float(self.q_lower[index]), float(self.q_upper[index])
        if spec.kind == "motor":
            return RotaryMotor(
                spec.name,
                spec.joint,
                index,
                spec.gear_ratio * lo,
                spec.gear_ratio * hi,
                spec.displacement_m3,
                spec.gear_ratio,
            )
        if spec.base_eye is None or spec.rod_eye is None:
            raise ModelError(
                f"actuator '{spec.name}'", None, "a cylinder needs a base and a rod eye"
            )
        base_frame = self._add_eye(f"{spec.name}_base_eye", spec.base_eye.link, spec.base_eye.xyz)
        rod_frame = self._add_eye(f"{spec.name}_rod_eye", spec.rod_eye.link, spec.rod_eye.xyz)
        cyl = Cylinder(
            spec.name,
            spec.joint,
            index,
            spec.length_min_m,
            spec.length_max_m,
            spec.bore_m,
            spec.rod_m,
            spec.base_eye.link,
            spec.rod_eye.link,
            spec.base_eye.xyz,
            spec.rod_eye.xyz,
            base_frame,
            rod_frame,
            self._triangle(j, base_frame, rod_frame, 0.5 * (lo + hi)),
        )
        return cyl

    def _add_eye(self, name: str, link: str, xyz: tuple[float, float, float]) -> int:
        body = self.model.frames[self._frame_id(link)]
        placement = body.placement * pin.SE3(np.eye(3), np.array(xyz))
        frame = pin.Frame(
            name, body.parentJoint, self._frame_id(link), placement, pin.FrameType.OP_FRAME
        )
        return int(self.model.addFrame(frame))

    def _triangle(
        self, j: int, base_frame: int, rod_frame: int, theta_mid: float
    ) -> Triangle | None:
        """Closed-form geometry if the base eye rides on j's parent and the rod eye on j."""
        model = self.model
        fb, fr = model.frames[base_frame], model.frames[rod_frame]
        if fb.parentJoint != model.parents[j] or fr.parentJoint != j:
            return None
        axis = self._joint_axis(j)
        base = model.jointPlacements[j].actInv(fb.placement).translation  # in joint frame at 0
        rod = fr.placement.translation
        u = np.cross(axis, [1.0, 0.0, 0.0])
        if np.linalg.norm(u) < 1e-6:
            u = np.cross(axis, [0.0, 1.0, 0.0])
        u /= np.linalg.norm(u)
        w = np.cross(axis, u)
        a = math.hypot(base @ u, base @ w)
        b = math.hypot(rod @ u, rod @ w)
        if a < 1e-9 or b < 1e-9:
            raise ModelError(
                f"joint '{model.names[j]}'", (a, b), "a cylinder eye lies on the joint axis"
            )
        alpha = math.atan2(base @ w, base @ u)
        beta = math.atan2(rod @ w, rod @ u)
        branch = 1.0 if math.sin(theta_mid + beta - alpha) >= 0.0 else -1.0
        return Triangle(a, b, alpha, beta, float(rod @ axis - base @ axis), branch, theta_mid)

    def _init_fast_path(self) -> None:
        """Per-actuator constants (Python floats) for :meth:`strokes_and_jacobian`."""
        self._tri: list[CosineLaw] = []
        self._general: list[tuple[int, Cylinder]] = []
        for k, cyl in self._cyl:
            t = cyl.triangle
            if t is None:
                self._general.append((k, cyl))
            else:
                self._tri.append(t.law(k, cyl.index))
        self._mot_gears = [(k, mot.index, mot.gear_ratio) for k, mot in self._mot]
        self._q_shape = (self.nq,)
        local = self._tool_axis_local
        unit = [k for k in range(3) if local[k] == 1.0 and np.count_nonzero(local) == 1]
        self._tool_axis_column = unit[0] if unit else -1
        self._jc_template = np.zeros((len(self.actuators), self.nq))
        for k, i, gear in self._mot_gears:
            self._jc_template[k, i] = gear
        m = pin.crba(self.model, self.data, self.neutral())
        self._crba_full = bool(np.allclose(m, m.T))

    def _check_stroke_range(self) -> None:
        """Every joint position within the limits must be producible by the strokes."""
        mid = 0.5 * (self.q_lower + self.q_upper)
        for act in self.actuators:
            i = act.index
            qs = np.tile(mid, (41, 1))
            qs[:, i] = np.linspace(self.q_lower[i], self.q_upper[i], 41)
            c = np.array([self.strokes(q)[self._act_pos(act)] for q in qs])
            d = np.diff(c)
            if not (np.all(d > 0) or np.all(d < 0)):
                raise ModelError(
                    f"actuator '{act.name}'",
                    (float(c.min()), float(c.max())),
                    f"stroke is not monotonic over the limits of joint '{act.joint}' "
                    "(the cylinder passes through a dead point)",
                )
            tol = 1e-6
            if c.min() < act.lower - tol or c.max() > act.upper + tol:
                raise ModelError(
                    f"actuator '{act.name}'",
                    (round(float(c.min()), 6), round(float(c.max()), 6)),
                    f"joint '{act.joint}' limits [{self.q_lower[i]:.4g}, {self.q_upper[i]:.4g}] rad "
                    f"need strokes outside [{act.lower:.4g}, {act.upper:.4g}]",
                )
            if isinstance(act, Cylinder) and act.triangle is not None:
                t = act.triangle
                s = np.sin(qs[:, i] + t.offset)
                if np.any(np.sign(s) != t.branch):
                    raise ModelError(
                        f"actuator '{act.name}'", None, "passes a dead point in its range"
                    )

    def _act_pos(self, act: Actuator) -> int:
        return self.actuators.index(act)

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
        pin.framesForwardKinematics(self.model, self.data, self._q(q))
        p: np.ndarray = self.data.oMf[self.tool_frame].translation.copy()
        return p

    def tool_pose(self, q: np.ndarray) -> pin.SE3:
        """Tool frame placement ``T_base_tool``."""
        pin.framesForwardKinematics(self.model, self.data, self._q(q))
        return self.data.oMf[self.tool_frame].copy()

    def tool_axis(self, q: np.ndarray) -> np.ndarray:
        """Unit tool axis in the base frame, shape (3,); (0, 0, -1) is vertical, down."""
        return np.asarray(self.tool_pose(q).rotation @ self._tool_axis_local)

    def tool_pitch(self, q: np.ndarray) -> float:
        """The thesis' pitch phi (rad): angle of the tool in the boom plane; -pi is vertical.

        For booms of the thesis' structure phi = theta2 + theta3 + theta4.
        """
        return self.state(q).pitch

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

    def task_jacobian(self, q: np.ndarray) -> np.ndarray:
        """Jacobian of (x, y, z, pitch) of the tool, shape (4, n)."""
        return self.state(q).J_task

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

    # ------------------------------------------------------------------ actuators
    def _strokes_from_data(self) -> np.ndarray:
        c = np.empty(len(self.actuators))
        oMf = self.data.oMf
        for k, cyl in self._cyl:
            c[k] = np.linalg.norm(oMf[cyl.rod_frame].translation - oMf[cyl.base_frame].translation)
        return c

    def strokes(self, q: np.ndarray) -> np.ndarray:
        """Actuator strokes: cylinder eye-to-eye lengths (m), motor shaft angles (rad)."""
        q = self._q(q)
        pin.framesForwardKinematics(self.model, self.data, q)
        c = self._strokes_from_data()
        for k, mot in self._mot:
            c[k] = mot.gear_ratio * q[mot.index]
        return c

    def _jc_from_data(self, c: np.ndarray) -> np.ndarray:
        jc = np.zeros((len(self.actuators), self.nq))
        oMf = self.data.oMf
        for k, cyl in self._cyl:
            d = (oMf[cyl.rod_frame].translation - oMf[cyl.base_frame].translation) / c[k]
            jr = pin.getFrameJacobian(self.model, self.data, cyl.rod_frame, _WORLD).reshape(
                6, self.nq
            )[:3]
            jb = pin.getFrameJacobian(self.model, self.data, cyl.base_frame, _WORLD).reshape(
                6, self.nq
            )[:3]
            jc[k] = d @ (jr - jb)
        for k, mot in self._mot:
            jc[k, mot.index] = mot.gear_ratio
        return jc

    def actuator_jacobian(self, q: np.ndarray) -> np.ndarray:
        """Actuator Jacobian J_c, c_dot = J_c q_dot, shape (m, n), exact from eye Jacobians."""
        q = self._q(q)
        pin.computeJointJacobians(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)
        c = self.strokes_no_fk(q)
        return self._jc_from_data(c)

    def strokes_no_fk(self, q: np.ndarray) -> np.ndarray:
        """Strokes from the frame placements already in ``self.data`` (for internal reuse)."""
        c = self._strokes_from_data()
        for k, mot in self._mot:
            c[k] = mot.gear_ratio * q[mot.index]
        return c

    def strokes_closed_form(self, q: np.ndarray, data: pin.Data | None = None) -> np.ndarray:
        """Strokes at ``q`` like :meth:`strokes`, fast: the law of cosines (thesis Eq. 2.3) for
        cylinders that span exactly their joint, the eye frames for the others.

        Args:
            q: Joint positions (rad).
            data: Pinocchio data for the eye frames (default: the boom's own).
        """
        c = [0.0] * len(self.actuators)
        qs = q.tolist()
        cosine_strokes(self._tri, qs, c)
        for k, i, gear in self._mot_gears:
            c[k] = gear * qs[i]
        if self._general:
            data = self.data if data is None else data
            pin.framesForwardKinematics(self.model, data, q)
            for k, cyl in self._general:
                d = data.oMf[cyl.rod_frame].translation - data.oMf[cyl.base_frame].translation
                c[k] = float(np.linalg.norm(d))
        return np.array(c)

    def strokes_and_jacobian(
        self, q: np.ndarray, data: pin.Data | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Strokes, shape (m,), and J_c, shape (m, n), at ``q``, exact and fast: the law of
        cosines and dc/dtheta = a b sin(q) / c for cylinders that span exactly their joint,
        eye-frame Jacobians for the others (equal to :meth:`strokes` and
        :meth:`actuator_jacobian`).

        Args:
            q: Joint positions (rad).
            data: Pinocchio data for the eye frames (default: the boom's own).
        """
        c = [0.0] * len(self.actuators)
        jc = self._jc_template.copy()
        qs = q.tolist()
        cosine_strokes(self._tri, qs, c, jc)
        for k, i, gear in self._mot_gears:
            c[k] = gear * qs[i]
        if self._general:
            model = self.model
            data = self.data if data is None else data
            pin.computeJointJacobians(model, data, q)
            pin.updateFramePlacements(model, data)
            for k, cyl in self._general:
                d = data.oMf[cyl.rod_frame].translation - data.oMf[cyl.base_frame].translation
                c[k] = float(np.linalg.norm(d))
                jr = pin.getFrameJacobian(model, data, cyl.rod_frame, _WORLD).reshape(6, self.nq)[
                    :3
                ]
                jb = pin.getFrameJacobian(model, data, cyl.base_frame, _WORLD).reshape(6, self.nq)[
                    :3
                ]
                jc[k] = (d / c[k]) @ (jr - jb)
        return np.array(c), jc

    def joints_from_strokes(self, c: np.ndarray, q_guess: np.ndarray | None = None) -> np.ndarray:
        """Joint positions (rad) producing strokes ``c``.

        Closed form (law of cosines) for cylinders that span exactly their joint, division by
        the gear ratio for motors, and a Newton solve on the exact strokes otherwise.

        Raises:
            OutsideStrokeLimits: A stroke lies outside its actuator's limits.
        """
        c = np.asarray(c, dtype=float)
        for act, ck in zip(self.actuators, c, strict=True):
            act.check_stroke(float(ck), tol=1e-9)
        q = self.neutral() if q_guess is None else np.array(q_guess, dtype=float)
        newton = False
        for k, act in enumerate(self.actuators):
            if isinstance(act, RotaryMotor):
                q[act.index] = c[k] / act.gear_ratio
            elif isinstance(act, Cylinder) and act.triangle is not None:
                q[act.index] = act.triangle.joint_angle(float(c[k]))
            else:
                newton = True
        if newton:
            for _ in range(50):
                r = self.strokes(q) - c
                if np.max(np.abs(r)) < 1e-12:
                    break
                q = q - np.linalg.solve(self.actuator_jacobian(q), r)
        return q

    def check_stroke_limits(self, c: np.ndarray, tol: float = 0.0) -> None:
        """Raise if a stroke is outside its limits by more than ``tol``.

        Raises:
            OutsideStrokeLimits: Names the actuator, the value and the range.
        """
        for act, ck in zip(self.actuators, np.asarray(c, float), strict=True):
            act.check_stroke(float(ck), tol)

    def piston_forces(self, p1: np.ndarray, p2: np.ndarray) -> np.ndarray:
        """Actuator forces f = p1 A1 - p2 A2 (N; N m for motors) from pressures (Pa)."""
        return piston_forces(p1, p2, self.area_1, self.area_2)

    def piston_pressures(self, f: np.ndarray, back_pressure: float) -> tuple[np.ndarray, np.ndarray]:
        """Pressures (Pa) ``(p1, p2)`` giving forces ``f``, the unloaded side at ``back_pressure``
        (:func:`~breaker.model.actuator.piston_pressures`)."""
        return piston_pressures(f, back_pressure, self.area_1, self.area_2)

    def joint_torques(self, q: np.ndarray, f: np.ndarray) -> np.ndarray:
        """Joint torques tau = J_c^T f (N m) from actuator forces ``f``."""
        tau: np.ndarray = self.actuator_jacobian(q).T @ np.asarray(f, float)
        return tau

    def actuator_forces(self, q: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Actuator forces f = J_c^-T tau that produce joint torques ``tau``."""
        return np.linalg.solve(self.actuator_jacobian(q).T, np.asarray(tau, float))

    def tool_wrench(self, q: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """Task-space force F_x = J_x^-T tau: (Fx, Fy, Fz) in N and the pitch moment in N m."""
        return np.linalg.solve(self.state(q).J_task.T, np.asarray(tau, float))

    def combined_jacobian(self, q: np.ndarray) -> np.ndarray:
        """J = J_x J_c^-1, mapping actuator velocities to task velocities (x, y, z, pitch)."""
        s = self.state(q)
        return np.linalg.solve(s.J_c.T, s.J_task.T).T

    # ------------------------------------------------------------------ everything at once
    def state(self, q: np.ndarray) -> BoomState:
        """Evaluate the whole model at ``q``: tool pose and Jacobians, G, M, strokes and J_c.

        This is the once-per-control-cycle update. Strokes and J_c use the exact closed form of
        :class:`Triangle` for cylinders that span exactly their joint (the same geometry as the
        eye frames, tested against them) and the eye-frame Jacobians otherwise.
        """
        if type(q) is not np.ndarray or q.dtype != np.float64 or q.shape != self._q_shape:
            q = self._q(q)
        model, data = self.model, self.data
        j6 = pin.computeFrameJacobian(model, data, q, self.tool_frame, _WORLD)
        if self.nq == 1:  # Pinocchio hands back a flat (6,) array when n = 1
            j6 = j6.reshape(6, 1)
        # one fresh homogeneous matrix: the position, rotation and axis are views of it
        T = pin.updateFramePlacement(model, data, self.tool_frame).homogeneous
        rot = T[:3, :3]
        col = self._tool_axis_column
        axis = T[:3, col] if col >= 0 else rot @ self._tool_axis_local
        n = j6[3:, self._pitch_col]
        a0, a1, a2 = axis.tolist()
        n0, n1, _ = n.tolist()
        pitch = math.atan2(a2, n0 * a1 - n1 * a0) - 0.5 * math.pi
        pitch += _TWO_PI * round((self._pitch_ref - pitch) / _TWO_PI)
        j_task = j6[:4].copy()
        j_task[3] = n.dot(j6[3:])
        c, jc = self.strokes_and_jacobian(q)
        m = pin.crba(model, data, q)
        m = m.copy() if self._crba_full else np.triu(m) + np.triu(m, 1).T
        g = pin.computeGeneralizedGravity(model, data, q).copy()
        return BoomState(q.copy(), T[:3, 3], rot, axis, pitch, j_task[:3], j_task, g, m, c, jc)

    def summary(self, q: np.ndarray | None = None) -> dict[str, Any]:
        """A plain-data summary of the boom (for ``breaker info`` and ``make demo``)."""
        q = self.neutral() if q is None else self._q(q)
        s = self.state(q)
        f_hold = np.linalg.solve(s.J_c.T, s.gravity)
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
