"""The project's exceptions: one base class, subclasses that carry the offending values."""

from __future__ import annotations

from collections.abc import Sequence


class BreakerError(Exception):
    """Base class of every error raised by ``breaker``."""


class ModelError(BreakerError):
    """A boom description (URDF and its ``breaker:`` metadata) is invalid.

    Attributes:
        element: The element at fault, e.g. ``"link 'boom'"`` or ``"actuator 'lift_cylinder'"``.
        value: The offending value, as found in the file.
        reason: What is wrong and what is allowed.
        path: The file, when known.
    """

    def __init__(self, element: str, value: object, reason: str, path: str | None = None):
        self.element = element
        self.value = value
        self.reason = reason
        self.path = path
        where = f"{path}: " if path else ""
        super().__init__(f"{where}{element}: {reason} (got {value!r})")


class OutsideLimits(BreakerError):
    """A value lies outside its allowed range.

    Attributes:
        name: The joint or actuator.
        value: The value (SI units).
        lower: Lower bound.
        upper: Upper bound.
    """

    kind = "value"

    def __init__(self, name: str, value: float, lower: float, upper: float):
        self.name = name
        self.value = float(value)
        self.lower = float(lower)
        self.upper = float(upper)
        super().__init__(
            f"{self.kind} of {name!r} is {self.value:.6g}, outside [{self.lower:.6g}, "
            f"{self.upper:.6g}]"
        )


class OutsideStrokeLimits(OutsideLimits):
    """An actuator's stroke (cylinder eye-to-eye length in m, motor shaft angle in rad)."""

    kind = "stroke"

    @property
    def actuator(self) -> str:
        """The actuator's name."""
        return self.name


class OutsideJointLimits(OutsideLimits):
    """A joint position (rad) outside the URDF limits."""

    kind = "position"

    @property
    def joint(self) -> str:
        """The joint's name."""
        return self.name


class UnknownName(BreakerError, KeyError):
    """A name (joint, actuator, frame, cell) that does not exist.

    Attributes:
        kind: What was looked up, e.g. ``"joint"``.
        name: The name asked for.
        choices: The valid names.
    """

    def __init__(self, kind: str, name: str, choices: Sequence[str]):
        self.kind = kind
        self.name = name
        self.choices = tuple(choices)
        super().__init__(f"unknown {kind} {name!r}; valid: {', '.join(self.choices)}")

    def __str__(self) -> str:
        return str(self.args[0])


class UnreachableTarget(BreakerError):
    """No joint configuration reaches the target inside the limits.

    Attributes:
        target: The requested tool position (m, base frame).
        reason: Why it is not reachable.
        distance: Distance from the target to the nearest reachable point (m), when known.
        nearest: The nearest reachable tool position (m), when known.
    """

    def __init__(
        self,
        target: Sequence[float],
        reason: str,
        distance: float | None = None,
        nearest: Sequence[float] | None = None,
    ):
        self.target = tuple(float(x) for x in target)
        self.reason = reason
        self.distance = distance
        self.nearest = None if nearest is None else tuple(float(x) for x in nearest)
        tgt = ", ".join(f"{x:.3f}" for x in self.target)
        dist = "" if distance is None else f", {distance:.3f} m away"
        super().__init__(f"target ({tgt}) m is unreachable: {reason}{dist}")


class PlantError(BreakerError):
    """A plant (simulator or machine) was used wrongly: closed, or given a malformed command."""


class PlantFault(PlantError):
    """A fault on a running plant that forced the safe state (valves neutral, hammer off).

    Attributes:
        reason: What happened, e.g. ``"encoder 0x21 stale for 40 ms (limit 30 ms)"``.
    """

    def __init__(self, reason: str):
        self.reason = reason
        super().__init__(reason)
