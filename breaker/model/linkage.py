"""A cylinder that drives its joint through a four-bar linkage (H-link / dog-bone).

The linkage of a hammer (or bucket) cylinder: a *rocker* turns about a pivot on the driven
joint's parent link; a *coupler* joins the rocker's tip to a pin on the joint's child link; the
cylinder's rod eye is the rocker-coupler pin. With the parent link fixed the chain
``parent - rocker - coupler - child`` is a planar four-bar in the plane normal to the joint axis,
so the stroke is a function of that joint's angle alone. Written in the URDF as
``<breaker:linkage>`` (``urdf/README.md``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from breaker.errors import InvalidParameter


@dataclass(frozen=True)
class LinkageSpec:
    """A linkage as written in the URDF extension (SI units).

    Attributes:
        rocker_pivot: The rocker's pivot in the driven joint's parent link frame (m).
        rocker_length: Pivot to rod-eye pin (m).
        coupler_pin: The coupler's pin on the joint's child link, in its frame (m).
        coupler_length: Rod-eye pin to the coupler's pin (m).
        branch: +1 or -1: the sign, about the joint axis, of ``(D - B) x (C - B)`` with B the
            rocker pivot, C the rod eye and D the coupler pin (which of the two assemblies).
    """

    rocker_pivot: tuple[float, float, float]
    rocker_length: float
    coupler_pin: tuple[float, float, float]
    coupler_length: float
    branch: float


def _cross(ax: float, ay: float, bx: float, by: float) -> float:
    return ax * by - ay * bx


@dataclass(frozen=True)
class FourBar:
    """The planar geometry of a cylinder driving its joint through a four-bar, in the joint
    frame's plane normal to the axis (coordinates ``u, w``, the joint at the origin, ``u x w``
    along the axis).

    At joint angle ``theta`` the coupler pin is ``D = r (cos(theta + delta), sin(theta + delta))``;
    the rod eye C is where the circles ``|C - B| = rocker`` and ``|C - D| = coupler`` meet, on
    the side ``branch``; the stroke is ``c = sqrt(|C - E|^2 + dz^2)``.

    Attributes:
        base: The cylinder's base eye E (m).
        pivot: The rocker's pivot B (m).
        pin_radius: Joint axis to the coupler pin, r (m).
        pin_angle: Angle of the pin at theta = 0, delta (rad).
        rocker: Rocker length (m).
        coupler: Coupler length (m).
        dz: Axial offset of the rod eye from the base eye (m).
        branch: +1 or -1 (see :class:`LinkageSpec`).
        theta_lower: Lowest joint angle (rad), for the inverse.
        theta_upper: Highest joint angle (rad).
    """

    base: tuple[float, float]
    pivot: tuple[float, float]
    pin_radius: float
    pin_angle: float
    rocker: float
    coupler: float
    dz: float
    branch: float
    theta_lower: float
    theta_upper: float

    def pin(self, theta: float) -> tuple[float, float]:
        """The coupler pin D (m) at joint angle ``theta`` (rad)."""
        a = theta + self.pin_angle
        return self.pin_radius * math.cos(a), self.pin_radius * math.sin(a)

    def rod_eye(self, theta: float) -> tuple[float, float]:
        """The rod eye C (m), the rocker-coupler pin, at joint angle ``theta`` (rad).

        Raises:
            InvalidParameter: The linkage cannot close at this angle.
        """
        bx, by = self.pivot
        dx, dy = self.pin(theta)
        ex, ey = dx - bx, dy - by
        d2 = ex * ex + ey * ey
        d = math.sqrt(d2)
        l1, l2 = self.rocker, self.coupler
        a = (l1 * l1 - l2 * l2 + d2) / (2.0 * d)
        h2 = l1 * l1 - a * a
        if h2 < 0.0:
            raise InvalidParameter(
                "joint angle", theta, f"an angle at which rocker {l1} m and coupler {l2} m close"
            )
        h = self.branch * math.sqrt(h2)
        return bx + (a * ex - h * ey) / d, by + (a * ey + h * ex) / d

    def length_and_derivative(self, theta: float) -> tuple[float, float]:
        """Cylinder length c (m) and dc/dtheta (m/rad) at joint angle ``theta`` (rad).

        dC/dtheta from the two loop constraints differentiated, ``(C - B) . dC = 0`` and
        ``(C - D) . (dC - dD) = 0`` with ``dD = (-D_w, D_u)``.

        Raises:
            InvalidParameter: The linkage cannot close here, or sits at a toggle point.
        """
        cx, cy = self.rod_eye(theta)
        bx, by = self.pivot
        dx, dy = self.pin(theta)
        r1x, r1y = cx - bx, cy - by
        r2x, r2y = cx - dx, cy - dy
        rhs = r2x * -dy + r2y * dx
        det = _cross(r1x, r1y, r2x, r2y)
        if abs(det) < 1e-12 * self.rocker * self.coupler:
            raise InvalidParameter("joint angle", theta, "an angle off the linkage's toggle point")
        dcx = -r1y * rhs / det
        dcy = r1x * rhs / det
        px, py = cx - self.base[0], cy - self.base[1]
        c = math.sqrt(px * px + py * py + self.dz * self.dz)
        return c, (px * dcx + py * dcy) / c

    def length(self, theta: float) -> float:
        """Cylinder length (m) at joint angle ``theta`` (rad)."""
        return self.length_and_derivative(theta)[0]

    def joint_angle(self, length: float) -> float:
        """Joint angle (rad) in the joint's range at cylinder length ``length`` (m): Newton
        steps kept inside a bisection bracket (the stroke is monotonic over the range, which the
        boom checks at load).

        Raises:
            InvalidParameter: No angle in the range gives this length.
        """
        lo, hi = self.theta_lower, self.theta_upper
        c_lo, c_hi = self.length(lo) - length, self.length(hi) - length
        if c_lo * c_hi > 0.0:
            raise InvalidParameter(
                "length", length, f"a cylinder length between {c_lo + length:.6g} and {c_hi + length:.6g} m"
            )
        rising = c_hi > c_lo
        theta = 0.5 * (lo + hi)
        for _ in range(100):
            c, dc = self.length_and_derivative(theta)
            r = c - length
            if abs(r) < 1e-13:
                break
            if (r > 0.0) == rising:
                hi = theta
            else:
                lo = theta
            step = theta - r / dc if dc != 0.0 else lo
            theta = step if lo < step < hi else 0.5 * (lo + hi)
        return theta
