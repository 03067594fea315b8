"""Actuators: hydraulic cylinders spanning a joint, and rotary hydraulic motors.

A cylinder's *stroke* is its eye-to-eye length ``c`` (m); a motor's is its shaft angle (rad),
``gear_ratio`` times the joint angle. Forces are the piston force ``p1 A1 - p2 A2`` (N) for a
cylinder and the shaft torque ``D (p1 - p2) / (2 pi)`` (N m) for a motor, so that in both cases
``tau = J_c^T f`` maps them to joint torques.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from breaker.errors import OutsideStrokeLimits


@dataclass(frozen=True)
class Triangle:
    """The triangle a cylinder forms with the joint it spans (thesis Eq. 2.3).

    With the base eye at angle ``alpha`` and the rod eye at ``beta + theta`` about the joint axis
    (``theta`` the joint angle), the cylinder length is
    ``c^2 = a^2 + b^2 + dz^2 - 2 a b cos(theta + beta - alpha)``.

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

    def length(self, theta: float) -> float:
        """Cylinder length (m) at joint angle ``theta`` (rad)."""
        q = theta + self.beta - self.alpha
        return math.sqrt(self.a**2 + self.b**2 + self.dz**2 - 2.0 * self.a * self.b * math.cos(q))

    def derivative(self, theta: float) -> float:
        """dc/dtheta = a b sin(q) / c (m/rad)."""
        q = theta + self.beta - self.alpha
        return self.a * self.b * math.sin(q) / self.length(theta)

    def joint_angle(self, length: float) -> float:
        """Joint angle (rad) at cylinder length ``length`` (m), law of cosines.

        Raises:
            ValueError: No triangle has this length.
        """
        u = (self.a**2 + self.b**2 + self.dz**2 - length**2) / (2.0 * self.a * self.b)
        if not -1.0 <= u <= 1.0:
            raise ValueError(
                f"length {length:.6g} m closes no triangle with a={self.a}, b={self.b}"
            )
        theta = self.alpha - self.beta + self.branch * math.acos(u)
        return theta + 2.0 * math.pi * round((self.theta_mid - theta) / (2.0 * math.pi))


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
        """Actuator force (N) or torque (N m) from the two chamber or port pressures (Pa)."""
        return p1 * self.area_1 - p2 * self.area_2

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
