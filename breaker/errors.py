"""The project's exceptions: one base class, subclasses that carry the offending values."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence


class BreakerError(Exception):
    """Base class of every error raised by ``breaker``."""


class DescriptionError(BreakerError):
    """A data file (a boom's URDF, a site's TOML) holds an invalid entry.

    Attributes:
        element: The entry at fault, e.g. ``"link 'boom'"`` or the site key ``"grid.rows"``.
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
        super().__init__(f"{where}{self._where()}: {reason} (got {value!r})")

    def _where(self) -> str:
        return self.element


class ModelError(DescriptionError):
    """A boom description (URDF and its ``breaker:`` metadata) is invalid.

    ``element`` names the URDF element, e.g. ``"actuator 'lift_cylinder'"``.
    """


class SiteError(DescriptionError):
    """A site description (``sites/<name>.toml``) is invalid.

    ``element`` is the TOML key at fault, dotted (``"grid.cell_pitch_m"``), also as :attr:`key`.
    """

    @property
    def key(self) -> str:
        """The dotted TOML key at fault."""
        return self.element

    def _where(self) -> str:
        return f"site key {self.element!r}"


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


class MalformedFrame(PlantError):
    """A CAN frame that does not fit the database: unknown identifier, wrong length, bad content.

    The CAN driver counts these and ignores the frame.

    Attributes:
        kind: ``"unknown_id"``, ``"length"`` or ``"decode"``.
    """

    def __init__(self, kind: str, text: str):
        self.kind = kind
        super().__init__(text)


class ControlError(BreakerError):
    """A controller was configured or used wrongly."""


class InvalidParameter(BreakerError, ValueError):
    """A parameter outside its allowed range (any layer: model, control, plants, runs).

    Attributes:
        name: The parameter, e.g. ``"tau"``.
        value: The offending value.
        allowed: What is allowed, in words.
    """

    def __init__(self, name: str, value: object, allowed: str):
        self.name = name
        self.value = value
        self.allowed = allowed
        super().__init__(f"{name} = {value!r} is invalid: must be {allowed}")


class UnstableImpedance(ControlError):
    """A target impedance whose coupled loop would be unstable against an environment.

    Attributes:
        environment: The environment (mass kg, damping N s/m, stiffness N/m).
        poles: The coupled closed-loop poles (1/s); at least one has a positive real part.
        reason: What to change.
    """

    def __init__(self, environment: tuple[float, float, float], poles: Sequence[complex], reason: str):
        self.environment = environment
        self.poles = tuple(complex(p) for p in poles)
        self.reason = reason
        worst = max(self.poles, key=lambda p: p.real)
        m, b, k = environment
        super().__init__(
            f"impedance is unstable against the environment (m_e={m:.4g} kg, b_e={b:.4g} N s/m, "
            f"k_e={k:.4g} N/m): coupled pole {worst:.4g} 1/s in the right half-plane; {reason}"
        )


class TaskError(InvalidParameter):
    """An IK parameter (a task's or a limit's) is invalid; carries ``name``, ``value``, ``allowed``."""


class QpSolverError(BreakerError):
    """A QP backend failed with an error of its own.

    Attributes:
        solver: The backend's name.
        reason: The backend's message.
    """

    def __init__(self, solver: str, reason: str):
        self.solver = solver
        self.reason = reason
        super().__init__(f"QP solver {solver!r} failed: {reason}")


class IdentificationError(BreakerError):
    """Identification cannot proceed: bad options, too little data, a log it must refuse.

    Attributes:
        what: The item at fault, e.g. ``"log"`` or ``"option 'cutoff_hz'"``.
        reason: What is wrong and what is allowed.
    """

    def __init__(self, what: str, reason: str):
        self.what = what
        self.reason = reason
        super().__init__(f"{what}: {reason}")


class SessionError(BreakerError):
    """An operator request was refused; the message says why."""


class ServerError(BreakerError):
    """The web server cannot start (address in use, no TLS beyond loopback, ...)."""


class RequestRefused(BreakerError):
    """An HTTP request to the operator server refused before it reaches the session.

    Attributes:
        status: The HTTP status (401 not logged in, 403 foreign origin or CSRF, 413 too large,
            415 not JSON, 421 foreign Host, 422 invalid, 428 not confirmed, 409 refused).
        reason: What was wrong, for the client.
    """

    def __init__(self, status: int, reason: str):
        super().__init__(reason)
        self.status = status
        self.reason = reason


class VizError(BreakerError):
    """The preview cannot draw something: names what and why."""


class CommissioningError(BreakerError):
    """``breaker commission`` refused to start, or stopped with the valves neutral.

    Attributes:
        step: The step at fault (``"start pose"``, ``"valve lift_cylinder extend"``, ...).
        reason: What is wrong and what is allowed.
    """

    def __init__(self, step: str, reason: str):
        self.step = step
        self.reason = reason
        super().__init__(f"{step}: {reason}")


class UnsafeStartPose(CommissioningError):
    """The boom is not in a safe start pose: a joint (or stroke) outside the allowed range.

    Attributes:
        name: The joint (or actuator) at fault.
        value: Its position (rad; m or rad of a motor shaft for a stroke).
        lower: The lowest allowed value.
        upper: The highest allowed value.
    """

    def __init__(self, name: str, value: float, lower: float, upper: float, what: str = "joint"):
        self.name = name
        self.value = float(value)
        self.lower = float(lower)
        self.upper = float(upper)
        super().__init__(
            "start pose", f"{what} '{name}' at {value:.4g}, a safe start needs it in [{lower:.4g}, {upper:.4g}]"
        )


class ImplausibleValue(CommissioningError):
    """A measured or identified value lies outside physics (or the plausible band around it).

    Attributes:
        name: The value, e.g. ``"lift_cylinder overlap_extend"``.
        value: What was found.
        lower: The lowest allowed value.
        upper: The highest allowed value.
    """

    def __init__(self, name: str, value: float, lower: float, upper: float):
        self.name = name
        self.value = float(value)
        self.lower = float(lower)
        self.upper = float(upper)
        super().__init__("plausibility", f"{name} = {value:.4g} is outside [{lower:.4g}, {upper:.4g}]")


class PerceptionError(BreakerError):
    """A depth scan or its file cannot be used; nothing may be moved on its account.

    Attributes:
        what: The item at fault (``"scan"``, ``"ply file"``).
        value: The offending value (a count, a path).
        reason: What is wrong and what is needed.
    """

    def __init__(self, what: str, value: object, reason: str):
        self.what = what
        self.value = value
        self.reason = reason
        super().__init__(f"{what} {value!r}: {reason}")


class NodeMismatch(PlantFault):
    """A CAN node is not the device the boom's description (its DBC and EDS files) names, or
    does not hold the configuration the controller wrote: the controller refuses to enable.

    Attributes:
        node: The node, e.g. ``"EncoderLift (0x22)"``.
        obj: The object, e.g. ``"1018h sub 2 (Product code)"``.
        value: What the node holds (or why it refused the value).
        expected: What the description asks for.
    """

    def __init__(self, node: str, obj: str, value: object, expected: object):
        self.node = node
        self.obj = obj
        self.value = value
        self.expected = expected
        super().__init__(f"node {node}: object {obj} is {_shown(value)}, the boom's description asks for {_shown(expected)}")


def _shown(value: object) -> str:
    return f"0x{value:X}" if isinstance(value, int) and not isinstance(value, bool) and value > 9 else str(value)


def require_number(
    name: str,
    value: object,
    ok: Callable[[float], bool] = lambda v: True,
    allowed: str = "a finite number",
    error: Callable[[str, object, str], BreakerError] = InvalidParameter,
) -> float:
    """Return ``value`` as a float if it is a finite real number for which ``ok`` holds.

    The one field check of the settings dataclasses: a bool is not a number, NaN and infinities
    are refused before ``ok`` sees them.

    Args:
        name: The field, as the user wrote it (e.g. ``"settle_s"``).
        value: What was given.
        ok: The field's range, on the finite value.
        allowed: That range in words, with the unit (e.g. ``"finite and positive (s)"``).
        error: Builds the exception from ``(name, value, allowed)``; :class:`InvalidParameter` by
            default, a layer's own error where it has one.

    Raises:
        BreakerError: ``error(name, value, allowed)`` when the value is not allowed.
    """
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value) or not ok(value):
        raise error(name, value, allowed)
    return float(value)


def require_count(
    name: str,
    value: object,
    minimum: int = 1,
    error: Callable[[str, object, str], BreakerError] = InvalidParameter,
) -> int:
    """Return ``value`` if it is an integer (not a bool) of at least ``minimum``.

    Raises:
        BreakerError: ``error(name, value, "an integer >= minimum")`` otherwise.
    """
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise error(name, value, f"an integer >= {minimum}")
    return value


def require_flag(name: str, value: object, error: Callable[[str, object, str], BreakerError] = InvalidParameter) -> bool:
    """Return ``value`` if it is a bool (``1`` or ``"yes"`` are refused, not read as true).

    Raises:
        BreakerError: ``error(name, value, "a bool")`` otherwise.
    """
    if not isinstance(value, bool):
        raise error(name, value, "a bool")
    return value
