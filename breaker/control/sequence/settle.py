"""The settle's park band: where a stroke is close enough to its reference to shut its valve.

At rest a closed-centre valve whose compensation is off by ``d`` of spool travel is either a dead
zone (``d`` < 0: no flow until the loop's integral winds through it, and then a kick) or a relay
(``d`` > 0: any demand opens the real valve by ``d``); with the loop's integral, gear play or
static friction either one limit-cycles about the reference (the thesis plant's slew: +-12 mrad
through the whole settle with the learnt overlaps 0.006-0.011 too wide, a 0.02 m static error
with them 0.02 too narrow). No learnt overlap is exact to that: the scatter of the estimates is of
that size. So in the settle each stroke that has come within its band of the reference is
*parked* (its spool neutral, its integral held: the valve shut holds it, the error stays inside
the band), and only a stroke outside ``release`` bands drives again
(:meth:`breaker.control.actuator_controller.ActuatorController.step`'s ``park_band``).

The band comes from the settle's own tolerance on the tool (not from any boom's numbers): stroke
``k`` moves the tool tip by ``lever_k`` per unit of stroke (the column norm of the tool Jacobian
over the actuator Jacobian), and the ``n`` strokes share ``fraction`` of the tolerance equally
in quadrature, ``b_k = fraction * tol / (sqrt(n) lever_k)``: all strokes parked, the tool is
within ``fraction * tol`` of the travel point, well inside the settle's tolerance, so the dwell
ends.
"""

from __future__ import annotations

import math

import numpy as np

from breaker.model import BoomState

#: A stroke that moves the tool by less than this per unit of stroke (m per m or rad) is never
#: parked (its band would be unbounded).
MIN_LEVER = 1e-6


def park_band(state: BoomState, tolerance_m: float, fraction: float) -> np.ndarray:
    """Each stroke's park band (m or rad) at ``state``: ``fraction`` of the tool tolerance
    ``tolerance_m`` (m) shared in quadrature over the strokes, over the stroke's lever on the tool
    tip; 0 (never parked) for a stroke without a lever."""
    jc = np.asarray(state.J_c, float)
    lever_map = np.asarray(state.J_tool, float) @ np.linalg.pinv(jc)  # tool tip per unit stroke
    lever = np.sqrt(np.sum(lever_map * lever_map, axis=0))
    share = fraction * tolerance_m / math.sqrt(jc.shape[0])
    band: np.ndarray = np.where(lever > MIN_LEVER, share / np.maximum(lever, MIN_LEVER), 0.0)
    return band
