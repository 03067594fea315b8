"""Actuators: hydraulic cylinders spanning a joint, and rotary hydraulic motors.

A cylinder's *stroke* is its eye-to-eye length ``c`` (m); a motor's is its shaft angle (rad),
``gear_ratio`` times the joint angle. Forces are the piston force ``p1 A1 - p2 A2`` (N) for a
cylinder and the shaft torque ``D (p1 - p2) / (2 pi)`` (N m) for a motor, so that in both cases
``tau = J_c^T f`` maps them to joint torques.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from breaker.errors import InvalidParameter, OutsideStrokeLimits
from breaker.model.linkage import FourBar


class CosineLaw(NamedTuple):
    """The constants of one cylinder's law of cosines, precomputed for fast callers.

    ``c = sqrt(k - 2 ab cos(q[col] + offset))``, ``dc/dq[col] = ab sin(q[col] + offset) / c``.

    Attributes:
        row: The actuator's position in the boom's actuator order.
        col: The joint's index in the joint vector.
        offset: ``beta - alpha`` (rad).
        k: ``a^2 + b^2 + dz^2`` (m^2).
        ab: ``a b`` (m^2).
    """

    row: int
    col: int
    offset: float
    k: float
    ab: float


def cosine_strokes(
    laws: Sequence[CosineLaw], q: Sequence[float], c: list[float], jc: np.ndarray | None = None
) -> None:
    """Evaluate many laws of cosines at once, in place (the fast form of :meth:`Triangle.length`
    and :meth:`Triangle.derivative`).

    Args:
        laws: One entry per cylinder that spans exactly its joint.
        q: Joint positions (rad), a list for speed.
        c: Strokes (m), written at ``law.row``.
        jc: When given, the actuator Jacobian, written at ``(law.row, law.col)`` (m/rad).
    """
    sqrt, cos, sin = math.sqrt, math.cos, math.sin
    for row, col, offset, k, ab in laws:
        angle = q[col] + offset
        ck = sqrt(k - 2.0 * ab * cos(angle))
        c[row] = ck
        if jc is not None:
            jc[row, col] = ab * sin(angle) / ck


def cosine_strokes_array(
    theta: np.ndarray, k: np.ndarray, ab: np.ndarray, offset: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The law of cosines elementwise on arrays (the vectorised form of :func:`cosine_strokes`).

    Args:
        theta: Joint angles (rad).
        k: ``a^2 + b^2 + dz^2`` per cylinder (m^2), :attr:`CosineLaw.k`.
        ab: ``a b`` per cylinder (m^2).
        offset: ``beta - alpha`` per cylinder (rad).

    Returns:
        Lengths (m) and dc/dtheta (m/rad), broadcast over the inputs.
    """
    angle = theta + offset
    c: np.ndarray = np.sqrt(k - 2.0 * ab * np.cos(angle))
    dc: np.ndarray = ab * np.sin(angle) / c
    return c, dc


@dataclass(frozen=True)
class Triangle:
    """The triangle a cylinder forms with the joint it spans (thesis Eq. 2.3).

    With the base eye at angle ``alpha`` and the rod eye at ``beta + theta`` about the joint axis
    (``theta`` the joint angle), the cylinder length is
    ``c^2 = a^2 + b^2 + dz^2 - 2 a b cos(theta + beta - alpha)``. This class is the one place the
    law is written: the boom's strokes, the IK's stroke limits and identification use it, and
    fast callers precompute its :meth:`law` for :func:`cosine_strokes`.

    Attributes:
        a: Joint axis to base eye, in the plane normal to the axis (m).
        b: Joint axis to rod eye, in that plane (m).
        alpha: Angle of the base eye about the axis (rad).
        beta: Angle of the rod eye about the axis at theta = 0 (rad).
        dz: Offset of the eyes along the axis (m).
        branch: +1 or -1, the sign of sin(theta + beta - alpha) over the joint range.
        theta_mid: A joint angle inside the range, to pick the 2 pi branch (rad).
    """

    a: float
    b: float
    alpha: float
    beta: float
    dz: float
    branch: float
    theta_mid: float

    @property
    def offset(self) -> float:
        """``beta - alpha`` (rad): the triangle's angle at the joint is ``theta + offset``."""
        return self.beta - self.alpha

    @property
    def k(self) -> float:
        """``a^2 + b^2 + dz^2`` (m^2)."""
        return self.a**2 + self.b**2 + self.dz**2

    @property
    def ab(self) -> float:
        """``a b`` (m^2): also the curvature scale, ``|d^2 c / dtheta^2| <= ab / c``."""
        return self.a * self.b

    @property
    def length_range(self) -> tuple[float, float]:
        """The shortest and longest length any joint angle gives (m)."""
        return math.sqrt(max(self.k - 2.0 * self.ab, 0.0)), math.sqrt(self.k + 2.0 * self.ab)

    def law(self, row: int, col: int) -> CosineLaw:
        """The precomputed constants for :func:`cosine_strokes`.

        Args:
            row: The actuator's position in the boom's actuator order.
            col: The joint's index in the joint vector.
        """
        return CosineLaw(row, col, self.offset, self.k, self.ab)

    def length_and_derivative(self, theta: float) -> tuple[float, float]:
        """Cylinder length (m) and dc/dtheta (m/rad) at joint angle ``theta`` (rad)."""
        c = [0.0]
        jc = np.zeros((1, 1))
        cosine_strokes((self.law(0, 0),), (theta,), c, jc)
        return c[0], float(jc[0, 0])

    def length(self, theta: float) -> float:
        """Cylinder length (m) at joint angle ``theta`` (rad)."""
        c = [0.0]
        cosine_strokes((self.law(0, 0),), (theta,), c)
        return c[0]

    def derivative(self, theta: float) -> float:
        """dc/dtheta = a b sin(theta + offset) / c (m/rad)."""
        return self.length_and_derivative(theta)[1]

    def joint_angle(self, length: float) -> float:
        """Joint angle (rad) at cylinder length ``length`` (m), the inverse law of cosines.

        Raises:
            InvalidParameter: No triangle has this length.
        """
        u = (self.k - length**2) / (2.0 * self.ab)
        if not -1.0 <= u <= 1.0:
            lo, hi = self.length_range
            raise InvalidParameter("length", length, f"a cylinder length in [{lo:.6g}, {hi:.6g}] m")
        theta = self.alpha - self.beta + self.branch * math.acos(u)
        return theta + 2.0 * math.pi * round((self.theta_mid - theta) / (2.0 * math.pi))


def piston_forces(p1: ArrayLike, p2: ArrayLike, area_1: ArrayLike, area_2: ArrayLike) -> np.ndarray:
    """The piston law ``f = p1 A1 - p2 A2``, elementwise.

    Args:
        p1: Side-1 pressures (piston side / port A), Pa.
        p2: Side-2 pressures (rod side / port B), Pa.
        area_1: Side-1 areas (m^2; m^3/rad for motors).
        area_2: Side-2 areas.

    Returns:
        Forces (N) or motor torques (N m), broadcast over the inputs.
    """
    f: np.ndarray = np.asarray(p1, float) * area_1 - np.asarray(p2, float) * area_2
    return f


def forces_for_torques(jc: np.ndarray, tau: ArrayLike) -> np.ndarray:
    """Actuator forces ``f`` with ``J_c^T f = tau``: the solve when J_c is square, else (several
    actuators on a joint) the least-norm forces, which share a joint's torque between its
    actuators in proportion to their lever arms (equally between twins).

    Args:
        jc: The actuator Jacobian, shape (m, n), m >= n, full column rank.
        tau: Joint torques (N m), shape (n,).

    Returns:
        Forces (N; N m for motors), shape (m,).
    """
    tau = np.asarray(tau, float)
    if jc.shape[0] == jc.shape[1]:
        return np.asarray(np.linalg.solve(jc.T, tau))
    return np.asarray(np.linalg.lstsq(jc.T, tau, rcond=None)[0])


def reflected_inertia(
    jc: np.ndarray, mass_matrix: np.ndarray, stiffness: np.ndarray, joints: Sequence[int]
) -> np.ndarray:
    """The inertia each actuator moves, for its hydraulic natural frequency sqrt(k / m).

    With one actuator per joint the diagonal of ``J_c^-T M J_c^-1``. With several on a joint
    the joint motion is shared in proportion to stiffness, ``P = (J_c^T K J_c)^-1 J_c^T K``
    (equal to ``J_c^-1`` when J_c is square), and each actuator carries its row of
    ``P^T M P`` summed over the actuators of its joint: twins each carry half the inertia, so
    each has the frequency of the joint driven by both.

    Args:
        jc: Actuator Jacobian, shape (m, n).
        mass_matrix: Joint-space mass matrix M (kg m^2), shape (n, n).
        stiffness: Hydraulic stiffness per actuator (N/m; N m/rad for motors), shape (m,).
        joints: The joint index each actuator drives, length m.

    Returns:
        Inertia per actuator (kg; kg m^2 for motors), shape (m,).
    """
    if jc.shape[0] == jc.shape[1]:
        jci = np.linalg.inv(jc)
        return np.asarray(np.diag(jci.T @ mass_matrix @ jci)).copy()
    kj = stiffness[:, None] * jc
    share = np.linalg.solve(jc.T @ kj, kj.T)
    m_c = share.T @ mass_matrix @ share
    same = np.equal.outer(np.asarray(joints), np.asarray(joints))
    return np.asarray((m_c * same).sum(axis=1))


def piston_pressures(
    f: ArrayLike, back_pressure: float, area_1: ArrayLike, area_2: ArrayLike
) -> tuple[np.ndarray, np.ndarray]:
    """The inverse of :func:`piston_forces` with the unloaded side at ``back_pressure``.

    A pushing force (``f >= 0``) is carried by side 1, a pulling one by side 2.

    Args:
        f: Forces (N) or motor torques (N m).
        back_pressure: Pressure of the unloaded side (Pa).
        area_1: Side-1 areas (m^2; m^3/rad for motors).
        area_2: Side-2 areas.

    Returns:
        ``(p1, p2)`` (Pa) with ``piston_forces(p1, p2, area_1, area_2) == f``.
    """
    f = np.asarray(f, float)
    a1, a2 = np.asarray(area_1, float), np.asarray(area_2, float)
    push = f >= 0.0
    p1 = np.where(push, (f + back_pressure * a2) / a1, back_pressure)
    p2 = np.where(push, back_pressure, (back_pressure * a1 - f) / a2)
    return p1, p2


@dataclass(frozen=True)
class Actuator:
    """What every actuator has.

    Attributes:
        name: Actuator name.
        joint: The joint it drives.
        index: That joint's index in the joint vector.
        lower: Lowest stroke (m for cylinders, rad of shaft for motors).
        upper: Highest stroke.
    """

    name: str
    joint: str
    index: int
    lower: float
    upper: float

    @property
    def kind(self) -> str:
        """``"cylinder"`` or ``"motor"``."""
        raise NotImplementedError

    @property
    def area_1(self) -> float:
        """Force per pressure on side 1 (piston side / port A): m^2, or m^3/rad for motors."""
        raise NotImplementedError

    @property
    def area_2(self) -> float:
        """Force per pressure on side 2 (rod side / port B): m^2, or m^3/rad for motors."""
        raise NotImplementedError

    def force(self, p1: float, p2: float) -> float:
        """Actuator force (N) or torque (N m) from the two chamber or port pressures (Pa).

        The piston law ``p1 A1 - p2 A2`` (:func:`piston_forces` for many at once).
        """
        return float(piston_forces(p1, p2, self.area_1, self.area_2))

    def check_stroke(self, stroke: float, tol: float = 0.0) -> None:
        """Raise if ``stroke`` lies outside the limits by more than ``tol``.

        Raises:
            OutsideStrokeLimits: With the actuator, the value and the range.
        """
        if not self.lower - tol <= stroke <= self.upper + tol:
            raise OutsideStrokeLimits(self.name, stroke, self.lower, self.upper)


@dataclass(frozen=True)
class Cylinder(Actuator):
    """A double-acting hydraulic cylinder between two eyes.

    Attributes:
        bore_m: Piston diameter (m).
        rod_m: Rod diameter (m).
        base_link: Link of the base (barrel) eye.
        rod_link: Link of the rod eye.
        base_xyz: Base eye in its link's frame (m).
        rod_xyz: Rod eye in its link's frame (m).
        base_frame: Pinocchio frame id of the base eye.
        rod_frame: Pinocchio frame id of the rod eye.
        triangle: Closed-form geometry when the cylinder spans exactly its joint, else None.
        linkage: The four-bar it drives its joint through, else None (then ``rod_link`` and
            ``rod_xyz`` are the coupler's pin on the joint's child link).
    """

    bore_m: float
    rod_m: float
    base_link: str
    rod_link: str
    base_xyz: tuple[float, float, float]
    rod_xyz: tuple[float, float, float]
    base_frame: int
    rod_frame: int
    triangle: Triangle | None
    linkage: FourBar | None = None

    @property
    def kind(self) -> str:
        """Always ``"cylinder"``."""
        return "cylinder"

    @property
    def area_piston(self) -> float:
        """Piston-side area A1 (m^2)."""
        return math.pi / 4.0 * self.bore_m**2

    @property
    def area_rod(self) -> float:
        """Rod-side (annulus) area A2 (m^2)."""
        return math.pi / 4.0 * (self.bore_m**2 - self.rod_m**2)

    @property
    def area_1(self) -> float:
        """A1 (m^2)."""
        return self.area_piston

    @property
    def area_2(self) -> float:
        """A2 (m^2)."""
        return self.area_rod

    @property
    def stroke_length(self) -> float:
        """Usable stroke, upper minus lower eye-to-eye length (m)."""
        return self.upper - self.lower


@dataclass(frozen=True)
class RotaryMotor(Actuator):
    """A hydraulic motor driving its joint through a gear.

    Attributes:
        displacement_m3: Displacement per revolution (m^3/rev).
        gear_ratio: Motor revolutions per joint revolution.
    """

    displacement_m3: float
    gear_ratio: float

    @property
    def kind(self) -> str:
        """Always ``"motor"``."""
        return "motor"

    @property
    def displacement_rad(self) -> float:
        """Displacement per radian of shaft, D / (2 pi) (m^3/rad)."""
        return self.displacement_m3 / (2.0 * math.pi)

    @property
    def area_1(self) -> float:
        """D / (2 pi) (m^3/rad): the shaft torque is D (p1 - p2) / (2 pi)."""
        return self.displacement_rad

    @property
    def area_2(self) -> float:
        """D / (2 pi) (m^3/rad)."""
        return self.displacement_rad
