"""Errors of the control layer."""

from __future__ import annotations

from collections.abc import Sequence

from breaker.errors import BreakerError


class ControlError(BreakerError):
    """A controller was configured or used wrongly."""


class InvalidParameter(ControlError, ValueError):
    """A control parameter outside its allowed range.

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
