"""The boom's actuator space: its cylinders and motors, strokes c and the actuator Jacobian J_c.

:class:`ActuatorSpace` is a part of :class:`~breaker.model.Boom` (a base class holding the
actuator-layer methods); use it through a boom: ``boom.strokes(q)``,
``boom.strokes_and_jacobian(q)``. Strokes are cylinder eye-to-eye lengths (m) and motor shaft
angles (rad), in the order of the joints they drive (``Boom.actuator_names``).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from breaker.errors import InvalidParameter, ModelError
from breaker.model.actuator import (
    Actuator,
    CosineLaw,
    Cylinder,
    RotaryMotor,
    Triangle,
    cosine_strokes,
    forces_for_torques,
    piston_forces,
    piston_pressures,
)
from breaker.model.description import ActuatorSpec, BoomDescription
from breaker.model.linkage import FourBar

_WORLD = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


class ActuatorSpace:
    """The actuator layer of a boom: building the actuators, strokes, J_c, forces and pressures.

    A base class of :class:`~breaker.model.Boom`, which sets the attributes declared here.
    """

    model: pin.Model
    data: pin.Data
    description: BoomDescription
    nq: int
    q_lower: np.ndarray
    q_upper: np.ndarray
    actuators: tuple[Actuator, ...]
    area_1: np.ndarray
    area_2: np.ndarray
    _cyl: list[tuple[int, Cylinder]]
    _mot: list[tuple[int, RotaryMotor]]

    if TYPE_CHECKING:  # defined by Boom

        def _q(self, q: np.ndarray) -> np.ndarray: ...

        def _frame_id(self, name: str) -> int: ...

        def _joint_axis(self, j: int) -> np.ndarray: ...

        def neutral(self) -> np.ndarray: ...

    # ------------------------------------------------------------------ construction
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
        if spec.base_eye is None or (spec.rod_eye is None and spec.linkage is None):
            raise ModelError(
                f"actuator '{spec.name}'", None, "a cylinder needs a base and a rod eye"
            )
        base_frame = self._add_eye(f"{spec.name}_base_eye", spec.base_eye.link, spec.base_eye.xyz)
        if spec.linkage is not None:
            lk = spec.linkage
            joint = next(jt for jt in self.description.joints if jt.name == spec.joint)
            pivot = self._add_eye(f"{spec.name}_rocker_pivot", joint.parent, lk.rocker_pivot)
            rod_frame = self._add_eye(f"{spec.name}_coupler_pin", joint.child, lk.coupler_pin)
            four_bar = self._four_bar(j, base_frame, pivot, rod_frame, spec, (lo, hi))
            rod_link, rod_xyz = joint.child, lk.coupler_pin
        else:
            assert spec.rod_eye is not None  # checked above
            rod_frame = self._add_eye(f"{spec.name}_rod_eye", spec.rod_eye.link, spec.rod_eye.xyz)
            four_bar = None
            rod_link, rod_xyz = spec.rod_eye.link, spec.rod_eye.xyz
        cyl = Cylinder(
            spec.name,
            spec.joint,
            index,
            spec.length_min_m,
            spec.length_max_m,
            spec.bore_m,
            spec.rod_m,
            spec.base_eye.link,
            rod_link,
            spec.base_eye.xyz,
            rod_xyz,
            base_frame,
            rod_frame,
            None if four_bar else self._triangle(j, base_frame, rod_frame, 0.5 * (lo + hi)),
            four_bar,
        )
        return cyl

    def _plane(self, j: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The joint's axis and two unit vectors ``u, w`` spanning the plane normal to it."""
        axis = self._joint_axis(j)
        u = np.cross(axis, [1.0, 0.0, 0.0])
        if np.linalg.norm(u) < 1e-6:
            u = np.cross(axis, [0.0, 1.0, 0.0])
        u /= np.linalg.norm(u)
        return axis, u, np.cross(axis, u)

    def _four_bar(
        self,
        j: int,
        base_frame: int,
        pivot_frame: int,
        pin_frame: int,
        spec: ActuatorSpec,
        limits: tuple[float, float],
    ) -> FourBar:
        """The linkage's planar geometry in joint j's frame at theta = 0."""
        assert spec.linkage is not None  # only called for a linkage
        model = self.model
        axis, u, w = self._plane(j)
        to_joint = model.jointPlacements[j]
        base = to_joint.actInv(model.frames[base_frame].placement).translation
        pivot = to_joint.actInv(model.frames[pivot_frame].placement).translation
        pin_frame_ = model.frames[pin_frame]
        if pin_frame_.parentJoint != j:
            raise ModelError(
                f"actuator '{spec.name}'", spec.joint, "the coupler pin must ride on the driven joint"
            )
        pin_ = pin_frame_.placement.translation
        return FourBar(
            (float(base @ u), float(base @ w)),
            (float(pivot @ u), float(pivot @ w)),
            math.hypot(pin_ @ u, pin_ @ w),
            math.atan2(pin_ @ w, pin_ @ u),
            spec.linkage.rocker_length,
            spec.linkage.coupler_length,
            float(pivot @ axis - base @ axis),
            spec.linkage.branch,
            limits[0],
            limits[1],
        )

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
        axis, u, w = self._plane(j)
        base = model.jointPlacements[j].actInv(fb.placement).translation  # in joint frame at 0
        rod = fr.placement.translation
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

    def _init_stroke_constants(self) -> None:
        """Per-actuator constants (Python floats) for :meth:`strokes_and_jacobian`."""
        self._tri: list[CosineLaw] = []
        self._general: list[tuple[int, Cylinder]] = []
        self._linked: list[tuple[int, int, FourBar]] = []
        for k, cyl in self._cyl:
            t = cyl.triangle
            if cyl.linkage is not None:
                self._linked.append((k, cyl.index, cyl.linkage))
            elif t is None:
                self._general.append((k, cyl))
            else:
                self._tri.append(t.law(k, cyl.index))
        self._mot_gears = [(k, mot.index, mot.gear_ratio) for k, mot in self._mot]
        self._jc_template = np.zeros((len(self.actuators), self.nq))
        for k, i, gear in self._mot_gears:
            self._jc_template[k, i] = gear

    def _check_stroke_range(self) -> None:
        """Every joint position within the limits must be producible by the strokes."""
        mid = 0.5 * (self.q_lower + self.q_upper)
        for act in self.actuators:
            i = act.index
            qs = np.tile(mid, (41, 1))
            qs[:, i] = np.linspace(self.q_lower[i], self.q_upper[i], 41)
            try:
                c = np.array([self.strokes(q)[self._act_pos(act)] for q in qs])
            except InvalidParameter as err:
                raise ModelError(
                    f"actuator '{act.name}'",
                    err.value,
                    f"its linkage does not close (or toggles) over joint '{act.joint}''s limits",
                ) from err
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

    # ------------------------------------------------------------------ strokes and J_c
    def _strokes_from_data(self) -> np.ndarray:
        c = np.empty(len(self.actuators))
        oMf = self.data.oMf
        for k, cyl in self._cyl:
            if cyl.linkage is None:
                c[k] = np.linalg.norm(oMf[cyl.rod_frame].translation - oMf[cyl.base_frame].translation)
        return c

    def _linkage_strokes(self, qs: list[float], c: list[float] | np.ndarray, jc: np.ndarray | None = None) -> None:
        """Strokes (and J_c entries) of the linkage cylinders, in place."""
        for k, i, four_bar in self._linked:
            ck, dk = four_bar.length_and_derivative(qs[i])
            c[k] = ck
            if jc is not None:
                jc[k, i] = dk

    def eye_positions(self, q: np.ndarray) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """Every cylinder's base and rod eye in the base frame at ``q`` (m); a linkage
        cylinder's rod eye is the rocker-coupler pin, from its four-bar."""
        q = self._q(q)
        model, data = self.model, self.data
        pin.framesForwardKinematics(model, data, q)
        out = {}
        for _, cyl in self._cyl:
            base = data.oMf[cyl.base_frame].translation.copy()
            rod = data.oMf[cyl.rod_frame].translation.copy()
            if cyl.linkage is not None:
                j = int(model.frames[cyl.rod_frame].parentJoint)
                axis, u, w = self._plane(j)
                at_zero = data.oMi[model.parents[j]] * model.jointPlacements[j]
                pivot = at_zero.actInv(data.oMf[self._frame_id(f"{cyl.name}_rocker_pivot")].translation)
                cu, cw = cyl.linkage.rod_eye(float(q[cyl.index]))
                rod = at_zero.act(cu * u + cw * w + float(pivot @ axis) * axis)
            out[cyl.name] = (base, rod)
        return out

    def strokes(self, q: np.ndarray) -> np.ndarray:
        """Actuator strokes: cylinder eye-to-eye lengths (m), motor shaft angles (rad)."""
        q = self._q(q)
        pin.framesForwardKinematics(self.model, self.data, q)
        c = self._strokes_from_data()
        for k, mot in self._mot:
            c[k] = mot.gear_ratio * q[mot.index]
        self._linkage_strokes(q.tolist(), c)
        return c

    def _jc_from_data(self, q: np.ndarray, c: np.ndarray) -> np.ndarray:
        jc = np.zeros((len(self.actuators), self.nq))
        oMf = self.data.oMf
        for k, cyl in self._cyl:
            if cyl.linkage is not None:
                continue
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
        self._linkage_strokes(q.tolist(), c, jc)
        return jc

    def actuator_jacobian(self, q: np.ndarray) -> np.ndarray:
        """Actuator Jacobian J_c, c_dot = J_c q_dot, shape (m, n), exact from eye Jacobians."""
        q = self._q(q)
        pin.computeJointJacobians(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)
        c = self.strokes_no_fk(q)
        return self._jc_from_data(q, c)

    def strokes_no_fk(self, q: np.ndarray) -> np.ndarray:
        """Strokes from the frame placements already in ``self.data`` (for internal reuse)."""
        c = self._strokes_from_data()
        for k, mot in self._mot:
            c[k] = mot.gear_ratio * q[mot.index]
        self._linkage_strokes(q.tolist(), c)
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
        if self._linked:
            self._linkage_strokes(qs, c)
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
        if self._linked:
            self._linkage_strokes(qs, c, jc)
        return np.array(c), jc

    def joints_from_strokes(self, c: np.ndarray, q_guess: np.ndarray | None = None) -> np.ndarray:
        """Joint positions (rad) producing strokes ``c``.

        Closed form (law of cosines) for cylinders that span exactly their joint, division by
        the gear ratio for motors, the linkage's inverse for a cylinder driving its joint
        through one, and a (least-squares) Newton solve on the exact strokes otherwise.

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
            elif isinstance(act, Cylinder) and act.linkage is not None:
                q[act.index] = act.linkage.joint_angle(float(c[k]))
            else:
                newton = True
        if newton:
            for _ in range(50):
                r = self.strokes(q) - c
                if np.max(np.abs(r)) < 1e-12:
                    break
                jc = self.actuator_jacobian(q)
                if jc.shape[0] == jc.shape[1]:
                    q = q - np.linalg.solve(jc, r)
                else:
                    q = q - np.linalg.lstsq(jc, r, rcond=None)[0]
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
        """Actuator forces f with J_c^T f = tau (N; N m for motors) that produce joint torques
        ``tau``: f = J_c^-T tau, or the least-norm forces when several actuators share a joint
        (:func:`~breaker.model.actuator.forces_for_torques`)."""
        return forces_for_torques(self.actuator_jacobian(q), tau)
