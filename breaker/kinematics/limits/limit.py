"""Base class of IK limits: linear inequalities on the joint step."""

from __future__ import annotations

import abc

import numpy as np

from breaker.kinematics.configuration import Configuration
from breaker.kinematics.constraint import Constraint


class Limit(abc.ABC):
    """A hard limit, linearised at the current configuration as ``G dq <= h``.

    Three kinds, which the solver enforces exactly in different ways:

    * rate limits (``is_rate_limit``: velocities) bound the step itself; a step that overshoots
      them at the QP solver's tolerance is scaled down;
    * linear state limits (``is_linear``: joint positions) are exact for any step; the end
      point is clipped;
    * nonlinear state limits (strokes, the floor) give ``h`` as the exact remaining margin,
      and :meth:`margin` evaluates it at the step's end point, where the step is cut back if
      the linearisation overshot.
    """

    #: True if the limit bounds the step (a velocity), not a quantity of the configuration.
    is_rate_limit: bool = False

    #: True if the limit is linear in q (exact for any step).
    is_linear: bool = False

    #: True if the limit is a box on the step, given by :meth:`bounds` (the solver passes it
    #: to the QP as variable bounds instead of the rows of :meth:`constraint`).
    is_box: bool = False

    #: Set False to switch the limit off (e.g. the floor during a contact approach).
    active: bool = True

    def bounds(self, configuration: Configuration, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """The box ``lower <= dq <= upper`` of a box limit (same set as :meth:`constraint`)."""
        raise NotImplementedError(f"{type(self).__name__} is not a box limit")

    @abc.abstractmethod
    def constraint(self, configuration: Configuration, dt: float) -> Constraint:
        """The limit on the step ``dq`` over ``dt`` (s) from ``configuration``."""

    def margin(self, end: Configuration) -> np.ndarray:
        """The exact margins (the ``h`` rows) at a configuration without Jacobians.

        Only called for nonlinear state limits.
        """
        raise NotImplementedError(f"{type(self).__name__} is not a nonlinear state limit")

    def linearization_bound(self, step_l1: float) -> float | None:
        """An upper bound on ``|exact margin - (h - G dq)|`` over this limit's rows, for any
        step ``dq`` with ``sum |dq_i| <= step_l1`` (rad).

        When every nonlinear row's linearised margin exceeds the largest bound, the step holds
        exactly without evaluating its end point. None (the default) means no bound is known:
        the end point is evaluated. Only called for nonlinear state limits.
        """
        return None

    def gradient_bound(self) -> float | None:
        """An upper bound on ``|G_ij|`` over this limit's rows in every configuration (the
        margins' rate of change per rad of any one joint), or None (the default) if none is
        known.

        With it a step ``dq`` changes each row's linearised margin by at most
        ``gradient_bound() * sum |dq_i|``, so the end-point check can be skipped without even
        evaluating ``G dq``. Only called for nonlinear state limits.
        """
        return None

    @property
    def name(self) -> str:
        """The limit's name, for reports."""
        return type(self).__name__
