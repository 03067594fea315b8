"""The target impedance (admittance) of a boom's tool, per task axis, as its URDF gives it.

``<breaker:impedance axis="z" mass="..." damping="..." stiffness="..."/>`` at top level, at most
one per axis (``urdf/README.md``): the desired inertia, damping and stiffness of the tool along
that base axis, which the admittance filter of the breaking sequence realises (thesis 3.2.2,
``x_ref = x0 + Z^-1 (F_ext - F_ref)``). Written by ``breaker tune B --write`` from the design
against the boom's own Z position loop and oil columns; an axis without the element keeps the
sequence's configured behaviour (Z designed at assembly, X and Y stiff).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from breaker.errors import ModelError
from breaker.model.description import BoomDescription

#: Task axes an impedance element may name (base frame).
AXES = ("x", "y", "z")
_ATTRS = ("axis", "mass", "damping", "stiffness")


@dataclass(frozen=True)
class AxisImpedance:
    """One axis' target impedance (SI units).

    Attributes:
        axis: ``"x"``, ``"y"`` or ``"z"`` (base frame).
        mass: Desired inertia m_d (kg), > 0.
        damping: Desired damping b_d (N s/m), > 0.
        stiffness: Desired stiffness k_d (N/m), > 0.
    """

    axis: str
    mass: float
    damping: float
    stiffness: float

    def __post_init__(self) -> None:
        if self.axis not in AXES:
            raise ModelError("breaker:impedance", self.axis, f"axis must be one of {', '.join(AXES)}")
        for name in ("mass", "damping", "stiffness"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise ModelError(f"breaker:impedance axis '{self.axis}'", v, f"{name} must be a positive finite number")


def read_impedance(description: BoomDescription) -> dict[str, AxisImpedance]:
    """The URDF's impedance elements by axis (empty when it has none).

    Raises:
        ModelError: An element without a known axis, an axis given twice, an unknown attribute, or
            a value that is not a positive finite number; the message names the element.
    """
    path = description.path
    out: dict[str, AxisImpedance] = {}
    for attrs in description.extension.get("impedance", ()):
        axis = attrs.get("axis")
        where = f"breaker:impedance axis '{axis}'" if axis else "breaker:impedance"
        if axis not in AXES:
            raise ModelError("breaker:impedance", axis, f"needs axis= one of {', '.join(AXES)}", path)
        if axis in out:
            raise ModelError(where, axis, "is given more than once (one element per axis)", path)
        unknown = sorted(set(attrs) - set(_ATTRS))
        if unknown:
            raise ModelError(where, unknown, f"unknown attribute(s); allowed: {', '.join(_ATTRS)}", path)
        values = {}
        for name in ("mass", "damping", "stiffness"):
            raw = attrs.get(name)
            if raw is None:
                raise ModelError(where, None, f"attribute '{name}' is missing", path)
            try:
                values[name] = float(raw)
            except ValueError:
                raise ModelError(where, raw, f"{name} must be a number", path) from None
        try:
            out[axis] = AxisImpedance(axis, values["mass"], values["damping"], values["stiffness"])
        except ModelError as err:
            raise ModelError(err.element, err.value, err.reason, path) from None
    return out
