"""Closed-form inverse kinematics of a slewing boom with a planar three-link arm (thesis 2.1.1).

The structure is that of thesis Table 2.1: a slew joint about the vertical, then three parallel
horizontal joints (lift, tilt, breaker) whose axes are normal to the boom plane, and the tool tip
fixed on the last link. All lengths and offsets are read from the loaded Pinocchio model (joint
placements and the tool frame), never from constants:

* ``d1``, ``L1``: height and radial offset of the lift pivot from the slew base (the thesis'
  ``a1 = -L1``: positive ``L1`` puts the pivot behind the slew axis);
* ``L2``, ``L3``: lift pivot to tilt pivot, tilt pivot to breaker pivot;
* ``L4``, ``L6``: the tool tip's offset from the breaker pivot along ``x4`` and ``y4`` (DH rows 4
  and 5; the thesis' Eq. 2.5 names only ``L4``; our tool tip also lies ``L6`` along ``y4``).

In the boom plane (radial coordinate ``r`` from the slew axis, height ``z``) the thesis' forward
kinematics is::

    r = -L1 + L2 cos(t2) + L3 cos(t2 + t3) + L4 cos(phi) - L6 sin(phi)
    z =  d1 + L2 sin(t2) + L3 sin(t2 + t3) + L4 sin(phi) + L6 cos(phi),  phi = t2 + t3 + t4

and the inverse subtracts the tool offset to get the breaker pivot, solves the two-link arm on
the elbow-up branch (``sin t3 < 0``) with atan2, and closes ``t4 = phi - t2 - t3``; the slew angle
follows from the target's azimuth. Booms whose joint zeros do not line up with the DH frames get
constant angle offsets, read from the model as well.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from breaker.errors import ModelError, UnreachableTarget
from breaker.model import Boom

#: Pitch of a vertical, downward-pointing tool (rad), thesis convention.
VERTICAL_PITCH = -math.pi

_TOL = 1e-6


def _wrap(angle: float) -> float:
    """Angle wrapped to (-pi, pi]."""
    return math.atan2(math.sin(angle), math.cos(angle))


@dataclass(frozen=True)
class ArmGeometry:
    """The planar-arm parameters of a boom of the thesis' structure (m, rad).

    Attributes:
        d1: Lift pivot height above the base frame origin (m), a pedestal under the slew
            bearing included.
        L1: Lift pivot radial offset, positive behind the slew axis (m).
        lateral: Offset of the boom plane from the slew axis (m); 0 for the thesis' boom.
        L2: Lift pivot to tilt pivot (m).
        L3: Tilt pivot to breaker pivot (m).
        L4: Tool tip offset from the breaker pivot along x4 (m).
        L6: Tool tip offset from the breaker pivot along y4, the tool axis (m).
        slew_sign: +1 if the slew joint turns about +Z, -1 about -Z.
        slew_zero: Azimuth of the boom plane's radial direction at slew angle 0 (rad).
        signs: Rotation sense of lift, tilt and breaker in the plane (+1 lifts the tool).
        offsets: Link angles at zero joint angles: boom, arm (rad), and the pitch ``phi0``.
    """

    d1: float
    L1: float
    lateral: float
    L2: float
    L3: float
    L4: float
    L6: float
    slew_sign: float
    slew_zero: float
    signs: tuple[float, float, float]
    offsets: tuple[float, float, float]

    @classmethod
    def from_boom(cls, boom: Boom) -> ArmGeometry:
        """Read the geometry from the boom's Pinocchio model at zero joint angles.

        Raises:
            ModelError: The boom is not a slew joint followed by three parallel horizontal
                joints with the tool in their plane.
        """
        model = boom.model
        if boom.nq != 4 or model.njoints != 5:
            raise ModelError("robot", boom.joint_names, "closed-form IK needs exactly 4 joints")
        data = model.createData()
        q0 = np.zeros(4)
        pin.framesForwardKinematics(model, data, q0)
        axes = []
        for j in range(1, 5):
            axes.append(data.oMi[j].rotation @ _joint_axis(model, j))
        if abs(abs(axes[0][2]) - 1.0) > _TOL:
            raise ModelError(
                f"joint '{model.names[1]}'",
                axes[0].tolist(),
                "closed-form IK needs a vertical slew axis",
            )
        slew_sign = float(np.sign(axes[0][2]))
        n = axes[1]
        if abs(n[2]) > _TOL:
            raise ModelError(
                f"joint '{model.names[2]}'",
                n.tolist(),
                "closed-form IK needs a horizontal lift axis",
            )
        signs = []
        for j in (1, 2, 3):
            d = float(axes[j] @ n)
            if abs(abs(d) - 1.0) > _TOL:
                raise ModelError(
                    f"joint '{model.names[j + 1]}'",
                    axes[j].tolist(),
                    "closed-form IK needs lift, tilt and breaker axes parallel",
                )
            signs.append(d)
        e_r = np.cross([0.0, 0.0, 1.0], n)
        origin = data.oMi[1].translation
        pts = [data.oMi[j].translation - origin for j in (2, 3, 4)]
        tool = data.oMf[boom.tool_frame]
        pts.append(tool.translation - origin)
        lateral = float(pts[0] @ n)
        for p, name in zip(
            pts, ("lift pivot", "tilt pivot", "breaker pivot", "tool tip"), strict=True
        ):
            if abs(float(p @ n) - lateral) > _TOL:
                raise ModelError(
                    "robot", p.tolist(), f"closed-form IK needs the {name} in the boom plane"
                )
        if abs(origin[0]) > _TOL or abs(origin[1]) > _TOL:
            raise ModelError(
                f"joint '{model.names[1]}'",
                origin.tolist(),
                "closed-form IK needs the slew axis through the base origin",
            )
        rz = [(float(p @ e_r), float(p[2])) for p in pts]
        tool_axis = tool.rotation @ np.asarray(boom.description.tool_axis, dtype=float)
        if abs(float(tool_axis @ n)) > _TOL:
            raise ModelError(
                "tool", tool_axis.tolist(), "closed-form IK needs the tool axis in the boom plane"
            )
        # pitch phi = angle of the tool axis in the plane minus pi/2 (thesis: -pi is vertical)
        phi0 = math.atan2(float(tool_axis[2]), float(tool_axis @ e_r)) - 0.5 * math.pi
        (r2, z2), (r3, z3), (r4, z4), (rt, zt) = rz
        L2 = math.hypot(r3 - r2, z3 - z2)
        L3 = math.hypot(r4 - r3, z4 - z3)
        if L2 < _TOL or L3 < _TOL:
            raise ModelError(
                "robot", (L2, L3), "closed-form IK needs the boom and arm to have length"
            )
        off2 = math.atan2(z3 - z2, r3 - r2)
        off3 = math.atan2(z4 - z3, r4 - r3)
        dr, dz = rt - r4, zt - z4
        L4 = dr * math.cos(phi0) + dz * math.sin(phi0)
        L6 = -dr * math.sin(phi0) + dz * math.cos(phi0)
        # heights are measured from the slew joint's origin; the IK solves in the base frame
        return cls(
            d1=z2 + float(origin[2]), L1=-r2, lateral=lateral, L2=L2, L3=L3, L4=L4, L6=L6,
            slew_sign=slew_sign, slew_zero=math.atan2(float(e_r[1]), float(e_r[0])),
            signs=(signs[0], signs[1], signs[2]), offsets=(off2, off3, phi0),
        )  # fmt: skip

    def planar_position(self, theta2: float, theta3: float, phi: float) -> tuple[float, float]:
        """Thesis forward kinematics in the plane: (r, z) of the tool tip (m) for DH angles."""
        r = -self.L1 + self.L2 * math.cos(theta2) + self.L3 * math.cos(theta2 + theta3)
        z = self.d1 + self.L2 * math.sin(theta2) + self.L3 * math.sin(theta2 + theta3)
        r += self.L4 * math.cos(phi) - self.L6 * math.sin(phi)
        z += self.L4 * math.sin(phi) + self.L6 * math.cos(phi)
        return r, z

    def dh_angles(self, q: np.ndarray) -> tuple[float, float, float, float]:
        """The thesis' angles (theta1, theta2, theta3, phi) of joint positions ``q`` (rad)."""
        s2, s3, s4 = self.signs
        o2, o3, phi0 = self.offsets
        t1 = self.slew_sign * float(q[0]) + self.slew_zero
        t2 = s2 * float(q[1]) + o2
        t23 = t2 + s3 * float(q[2]) + (o3 - o2)
        phi = s2 * float(q[1]) + s3 * float(q[2]) + s4 * float(q[3]) + phi0
        return t1, t2, t23 - t2, phi

    def forward(self, q: np.ndarray) -> np.ndarray:
        """Tool tip (x, y, z) in the base frame (m) from the thesis' closed form."""
        t1, t2, t3, phi = self.dh_angles(q)
        r, z = self.planar_position(t2, t3, phi)
        c, s = math.cos(t1), math.sin(t1)
        return np.array([c * r - s * self.lateral, s * r + c * self.lateral, z])


def _joint_axis(model: pin.Model, j: int) -> np.ndarray:
    short = model.joints[j].shortname()
    if short in ("JointModelRX", "JointModelRY", "JointModelRZ"):
        axis = np.zeros(3)
        axis["XYZ".index(short[-1])] = 1.0
        return axis
    if short == "JointModelRevoluteUnaligned":
        return np.array(model.joints[j].extract().axis, dtype=float)
    raise ModelError(f"joint '{model.names[j]}'", short, "closed-form IK needs revolute joints")


#: Joint-box samples on which the closed form is checked against the model at load.
VERIFY_SAMPLES = 64
#: Largest tool-tip (m) and pitch (rad) disagreement with the model accepted at load.
VERIFY_TOL = 1e-6


def verify_against_model(boom: Boom, geometry: ArmGeometry, samples: int = VERIFY_SAMPLES) -> float:
    """Check the closed-form FK against the model's (Pinocchio's) over the joint box.

    The box's corners' neighbourhood and interior are sampled (a fixed low-discrepancy set,
    so the check is repeatable); at each sample the tool tip and pitch must agree.

    Returns:
        The largest tool-tip disagreement (m).

    Raises:
        ModelError: A sample disagrees by more than :data:`VERIFY_TOL`, naming the
            configuration and the disagreement.
    """
    lo, hi = boom.q_lower, boom.q_upper
    u = halton(samples, boom.nq)
    worst = 0.0
    for q in lo + u * (hi - lo):
        p_model = boom.tool_position(q)
        err = float(np.linalg.norm(geometry.forward(q) - p_model))
        dpitch = abs(_wrap(geometry.dh_angles(q)[3] - boom.tool_pitch(q)))
        if err > VERIFY_TOL or dpitch > VERIFY_TOL:
            raise ModelError(
                "robot",
                np.round(q, 6).tolist(),
                f"closed-form FK differs from the model by {err:.6g} m and {dpitch:.3g} rad "
                "in pitch at these joint angles",
            )
        worst = max(worst, err)
    return worst


def halton(n: int, dim: int) -> np.ndarray:
    """The first ``n`` points of the Halton sequence in ``[0, 1)^dim`` (bases 2, 3, 5, ...)."""
    primes = (2, 3, 5, 7, 11, 13, 17, 19, 23, 29)[:dim]
    out = np.zeros((n, dim))
    for d, base in enumerate(primes):
        for i in range(n):
            f, k, x = 1.0, i + 1, 0.0
            while k:
                f /= base
                x += f * (k % base)
                k //= base
            out[i, d] = x
    return out


class ClosedFormIK:
    """The thesis' algebraic IK (elbow-up branch) for a boom of its structure.

    Args:
        boom: The boom; its geometry is read by :meth:`ArmGeometry.from_boom` and checked
            against the model by :func:`verify_against_model`.

    Raises:
        ModelError: The boom is not of the thesis' structure, or the closed form does not
            reproduce the model's forward kinematics.
    """

    def __init__(self, boom: Boom):
        self.boom = boom
        self.geometry = ArmGeometry.from_boom(boom)
        verify_against_model(boom, self.geometry)

    def solve(
        self,
        position: np.ndarray,
        pitch: float = VERTICAL_PITCH,
        slew_hint: float = 0.0,
        check_limits: bool = True,
    ) -> np.ndarray:
        """Joint positions (rad) that put the tool tip at ``position`` with pitch ``pitch``.

        Args:
            position: Tool tip (x, y, z) in the base frame (m).
            pitch: Tool pitch phi in the boom plane (rad); ``-pi`` is vertical, pointing down.
            slew_hint: Slew angle (rad) used when the target lies on the slew axis.
            check_limits: Also require joint and stroke limits.

        Raises:
            UnreachableTarget: Out of the arm's reach (with the distance to the nearest
                reachable point), or the solution breaks a joint or stroke limit.
        """
        p = np.asarray(position, dtype=float)
        first: UnreachableTarget | None = None
        for branch in (1.0, -1.0):  # tool in front of the slew axis, then behind it
            try:
                q = self._solve_branch(p, pitch, slew_hint, branch)
                if check_limits:
                    self._check(q, p)
                return q
            except UnreachableTarget as err:
                first = first or err
        assert first is not None
        raise first

    def _solve_branch(
        self, p: np.ndarray, pitch: float, slew_hint: float, branch: float
    ) -> np.ndarray:
        g = self.geometry
        x, y, z = float(p[0]), float(p[1]), float(p[2])
        horiz2 = x * x + y * y
        if horiz2 < g.lateral**2 - 1e-12:
            raise UnreachableTarget(
                p.tolist(),
                "closer to the slew axis than the boom plane's offset",
                abs(g.lateral) - math.sqrt(horiz2),
            )
        r = branch * math.sqrt(max(horiz2 - g.lateral**2, 0.0))
        if horiz2 < 1e-18:
            t1 = g.slew_sign * slew_hint + g.slew_zero
        else:
            t1 = math.atan2(y, x) - math.atan2(g.lateral, r)
        q1 = _wrap((t1 - g.slew_zero) * g.slew_sign)
        # breaker pivot from the tool tip (Eq. 2.5 with L6 as well), relative to the lift pivot
        xw = r + g.L1 - g.L4 * math.cos(pitch) + g.L6 * math.sin(pitch)
        zw = z - g.d1 - g.L4 * math.sin(pitch) - g.L6 * math.cos(pitch)
        d2 = xw * xw + zw * zw
        c3 = (d2 - g.L2**2 - g.L3**2) / (2.0 * g.L2 * g.L3)
        if 1.0 < abs(c3) <= 1.0 + 1e-12:  # on the reach boundary up to rounding
            c3 = math.copysign(1.0, c3)
        if not -1.0 <= c3 <= 1.0:
            d = math.sqrt(d2)
            d_near = min(max(d, abs(g.L2 - g.L3)), g.L2 + g.L3)
            scale = d_near / d if d > 0 else 1.0
            r_near = (xw * scale) - g.L1 + g.L4 * math.cos(pitch) - g.L6 * math.sin(pitch)
            z_near = zw * scale + g.d1 + g.L4 * math.sin(pitch) + g.L6 * math.cos(pitch)
            c, s = math.cos(t1), math.sin(t1)
            nearest = (c * r_near - s * g.lateral, s * r_near + c * g.lateral, z_near)
            why = "beyond the arm's reach" if c3 > 1.0 else "too close for the folded arm"
            raise UnreachableTarget(
                p.tolist(),
                f"{why} at pitch {pitch:.4f} rad (nearest: the arm's reach boundary, joint limits not applied)",
                abs(d - d_near),
                nearest,
            )
        t3 = math.atan2(-math.sqrt(1.0 - c3 * c3), c3)  # elbow up
        k1 = g.L2 + g.L3 * math.cos(t3)
        k2 = g.L3 * math.sin(t3)
        t2 = math.atan2(zw * k1 - xw * k2, xw * k1 + zw * k2)
        s2, s3, s4 = g.signs
        o2, o3, phi0 = g.offsets
        q2 = (t2 - o2) * s2
        q3 = (t3 - (o3 - o2)) * s3
        q4 = (pitch - phi0 - s2 * q2 - s3 * q3) * s4
        return self._into_range(np.array([q1, q2, q3, q4]))

    def _into_range(self, q: np.ndarray) -> np.ndarray:
        """Shift each angle by whole turns into the joint range when possible."""
        lo, hi = self.boom.q_lower, self.boom.q_upper
        out = q.copy()
        for i in range(q.size):
            mid = 0.5 * (lo[i] + hi[i])
            out[i] = q[i] + 2.0 * math.pi * round((mid - q[i]) / (2.0 * math.pi))
        return out

    def _check(self, q: np.ndarray, p: np.ndarray) -> None:
        boom = self.boom
        lo, hi = boom.q_lower, boom.q_upper
        for i, name in enumerate(boom.joint_names):
            if not lo[i] - 1e-9 <= q[i] <= hi[i] + 1e-9:
                raise UnreachableTarget(
                    p.tolist(),
                    f"joint {name!r} would be at {q[i]:.4f} rad, outside [{lo[i]:.4f}, {hi[i]:.4f}]",
                )
        c = boom.strokes_closed_form(q)  # (the eye frames' strokes to rounding, a tenth of the cost)
        for k, act in enumerate(boom.actuators):
            if not act.lower - 1e-9 <= c[k] <= act.upper + 1e-9:
                raise UnreachableTarget(
                    p.tolist(),
                    f"actuator {act.name!r} would be at stroke {c[k]:.4f}, outside [{act.lower:.4f}, {act.upper:.4f}]",
                )

    def is_reachable(self, position: np.ndarray, pitch: float = VERTICAL_PITCH) -> bool:
        """True if :meth:`solve` finds a solution inside the joint and stroke limits."""
        try:
            self.solve(position, pitch)
        except UnreachableTarget:
            return False
        return True
