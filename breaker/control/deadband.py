"""Valve deadband (positive overlap) compensation: actuator velocity demand -> spool set-point.

Proportional valves have a large positive overlap: no flow until the spool leaves the deadband.
The compensation inverts the valve's overlap model (thesis 4., after Nurmi and Mattila 2017):
the demanded flow ``Q = A v`` is turned into an opening beyond the deadband, divided by the flow
gain of the side that opens (the two sides' metering notches differ), scaled by the
metering-edge pressure drop when the chamber pressures are known (orifice law), and the
deadband is added on top in the direction of motion. The result is saturated to the valve's
travel.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from breaker.errors import InvalidParameter
from breaker.model import Boom
from breaker.model.hydraulics import Hydraulics


@dataclass(frozen=True)
class ValveSpec:
    """What the compensation needs to know about one actuator's valve section.

    The valve passes ``Q = g * nominal_flow * x * sqrt(dp / nominal_dp)`` per metering edge, where
    ``x`` in [0, 1] is the opening beyond the overlap: spool ``u`` > ``overlap_pos`` gives
    ``x = (u - overlap_pos) / (1 - overlap_pos)`` (positive flow, extending), and symmetric for
    negative spool with ``overlap_neg``; ``g`` is the flow gain of that side (``flow_gain_pos``
    or ``flow_gain_neg``).

    Attributes:
        nominal_flow_m3_s: Flow at full opening and the nominal drop (m^3/s).
        nominal_dp_pa: Nominal pressure drop per metering edge (Pa).
        overlap_pos: Deadband on the positive side (fraction of travel, [0, 1)).
        overlap_neg: Deadband on the negative side (fraction of travel, [0, 1)).
        area_in_pos: Area fed when moving positive (m^2; m^3/rad for a motor).
        area_in_neg: Area fed when moving negative.
        flow_gain_pos: Flow of the positive side relative to ``nominal_flow_m3_s`` (> 0).
        flow_gain_neg: Same for the negative side.
    """

    nominal_flow_m3_s: float
    nominal_dp_pa: float
    overlap_pos: float
    overlap_neg: float
    area_in_pos: float
    area_in_neg: float
    flow_gain_pos: float = 1.0
    flow_gain_neg: float = 1.0

    def __post_init__(self) -> None:
        for name in ("nominal_flow_m3_s", "nominal_dp_pa", "area_in_pos", "area_in_neg", "flow_gain_pos", "flow_gain_neg"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise InvalidParameter(name, v, "finite and positive")
        for name in ("overlap_pos", "overlap_neg"):
            v = getattr(self, name)
            if not (math.isfinite(v) and 0.0 <= v < 1.0):
                raise InvalidParameter(name, v, "in [0, 1) (fraction of spool travel)")


class DeadbandCompensation:
    """Vectorised inverse valve model for all actuators.

    Args:
        valves: One spec per actuator (actuator order).
        supply_pa: Supply pressure (Pa), for the pressure-drop scaling.
        tank_pa: Tank pressure (Pa).
        pressure_scaling: Scale the opening with the measured metering-edge drop (orifice law).
            Off for pressure-compensated valves, whose flow does not depend on the load.
        min_dp_pa: Floor of the metering-edge drop used in the scaling (Pa).
        spool_limit: Output saturation (fraction of travel, (0, 1]).
        threshold: Velocity demands with magnitude below this fraction of the full-opening
            velocity give spool 0 (no chattering across the deadband at rest).
    """

    def __init__(
        self,
        valves: Sequence[ValveSpec],
        supply_pa: float,
        tank_pa: float = 0.0,
        pressure_scaling: bool = True,
        min_dp_pa: float = 5e5,
        spool_limit: float = 1.0,
        threshold: float = 0.0,
    ):
        if not 0.0 < spool_limit <= 1.0:
            raise InvalidParameter("spool_limit", spool_limit, "in (0, 1]")
        if not supply_pa > tank_pa:
            raise InvalidParameter("supply_pa", supply_pa, f"above the tank pressure {tank_pa:g} Pa")
        if not 0.0 <= threshold < 1.0:
            raise InvalidParameter("threshold", threshold, "in [0, 1)")
        self.valves = tuple(valves)
        self.supply_pa = float(supply_pa)
        self.tank_pa = float(tank_pa)
        self.pressure_scaling = pressure_scaling
        self.min_dp_pa = float(min_dp_pa)
        self.spool_limit = float(spool_limit)
        self.threshold = float(threshold)
        #: Actuator index groups fed by one valve section (``Hydraulics.valve_groups``): each
        #: member gets the group's one set-point. Set by :func:`compensation_for`.
        self.shared: tuple[tuple[int, ...], ...] = ()
        v = self.valves
        # each side's full-opening flow at the nominal drop (nominal_flow * 1.0 is nominal_flow
        # exactly: a valve without per-side gains gives the same numbers as before)
        self._qp = np.array([s.nominal_flow_m3_s * s.flow_gain_pos for s in v])
        self._qm = np.array([s.nominal_flow_m3_s * s.flow_gain_neg for s in v])
        self._dpn = np.array([s.nominal_dp_pa for s in v])
        self._op = np.array([s.overlap_pos for s in v])
        self._on = np.array([s.overlap_neg for s in v])
        self._ap = np.array([s.area_in_pos for s in v])
        self._an = np.array([s.area_in_neg for s in v])
        self._qp_list, self._qm_list, self._dpn_list = self._qp.tolist(), self._qm.tolist(), self._dpn.tolist()
        self._op_list, self._on_list = self._op.tolist(), self._on.tolist()
        self._ap_list, self._an_list = self._ap.tolist(), self._an.tolist()
        self._fp = self._fn = [0.0] * len(v)

    def set_fade(self, fade_pos: Sequence[float], fade_neg: Sequence[float]) -> None:
        """Per actuator and side, openings below this fraction of the full opening get that side's
        overlap in proportion, not whole (0: whole, the default): a small demand on a faded side
        leaves the spool inside the overlap (a hook of :mod:`breaker.control.sequence.hammer`,
        which fades the side that would relieve the feed force).

        Raises:
            InvalidParameter: Not one value in [0, 1) per actuator and side.
        """
        for name, f in (("fade_pos", fade_pos), ("fade_neg", fade_neg)):
            if len(f) != len(self.valves) or not all(0.0 <= float(v) < 1.0 for v in f):
                raise InvalidParameter(name, list(f), f"one value in [0, 1) per actuator ({len(self.valves)})")
        self._fp, self._fn = [float(v) for v in fade_pos], [float(v) for v in fade_neg]

    def copy(self) -> DeadbandCompensation:
        """A compensation of the same valves and settings with the URDF's overlaps and flow gains
        (the online estimates written into this one are not carried over)."""
        return DeadbandCompensation(
            self.valves, self.supply_pa, self.tank_pa, self.pressure_scaling, self.min_dp_pa, self.spool_limit,
            self.threshold,
        )

    def set_overlap(self, k: int, overlap_pos: float, overlap_neg: float) -> None:
        """Compensate actuator ``k``'s valve with these overlaps from now on (fraction of travel;
        an online estimate, :mod:`breaker.control.adaptation`); its spec stays the URDF's.

        Raises:
            InvalidParameter: An overlap outside [0, 1).
        """
        for name, v in (("overlap_pos", overlap_pos), ("overlap_neg", overlap_neg)):
            if not (math.isfinite(v) and 0.0 <= v < 1.0):
                raise InvalidParameter(name, v, "in [0, 1) (fraction of spool travel)")
        self._op[k], self._on[k] = overlap_pos, overlap_neg
        self._op_list[k], self._on_list[k] = float(overlap_pos), float(overlap_neg)

    def set_flow_gain(self, k: int, flow_gain_pos: float, flow_gain_neg: float) -> None:
        """Compensate actuator ``k``'s valve with these flow gains from now on (relative to its
        nominal flow, as :class:`ValveSpec`; an online estimate, :mod:`breaker.control.adaptation`);
        its spec stays the URDF's.

        Raises:
            InvalidParameter: A gain that is not finite and positive.
        """
        for name, g in (("flow_gain_pos", flow_gain_pos), ("flow_gain_neg", flow_gain_neg)):
            if not (math.isfinite(g) and g > 0.0):
                raise InvalidParameter(name, g, "finite and positive")
        spec = self.valves[k]
        self._qp[k] = spec.nominal_flow_m3_s * flow_gain_pos
        self._qm[k] = spec.nominal_flow_m3_s * flow_gain_neg
        self._qp_list[k], self._qm_list[k] = float(self._qp[k]), float(self._qm[k])

    def max_velocity(self) -> tuple[np.ndarray, np.ndarray]:
        """Velocity at full opening and nominal drop, positive and negative (m/s, rad/s)."""
        return self._qp / self._ap, self._qm / self._an

    def _openings(self, velocity: np.ndarray, p1: np.ndarray | None, p2: np.ndarray | None) -> list[float]:
        """:meth:`opening` on Python floats (a few actuators: cheaper than a dozen numpy calls,
        the same IEEE operations in the same order, so the same numbers)."""
        v = np.asarray(velocity, float).tolist()
        ap, an, qp, qm = self._ap_list, self._an_list, self._qp_list, self._qm_list
        scaled = self.pressure_scaling and p1 is not None and p2 is not None
        if scaled:
            supply, floor, dpn = self.supply_pa, self.min_dp_pa, self._dpn_list
            pa = np.asarray(p1, float).tolist()
            pb = np.asarray(p2, float).tolist()
        out = []
        for k, vk in enumerate(v):
            pos = vk >= 0.0
            q = vk * (ap[k] if pos else an[k])
            if scaled:
                # meter-in edge: P->A when positive, P->B when negative (in steady motion the
                # meter-out edge passes the matching flow at the pressures it sets)
                dp_in = supply - (pa[k] if pos else pb[k])
                q = q / math.sqrt(max(dp_in, floor) / dpn[k])
            out.append(min(max(q / (qp[k] if pos else qm[k]), -1.0), 1.0))  # (a NaN stays NaN)
        return out

    def opening(self, velocity: np.ndarray, p1: np.ndarray | None = None, p2: np.ndarray | None = None) -> np.ndarray:
        """Signed opening beyond the deadband in [-1, 1] that gives ``velocity``."""
        return np.array(self._openings(velocity, p1, p2))

    def spool(self, velocity: np.ndarray, p1: np.ndarray | None = None, p2: np.ndarray | None = None) -> np.ndarray:
        """Spool set-point per actuator (fraction of travel) for a velocity demand (m/s, rad/s).

        Args:
            velocity: Demanded actuator velocity (stroke units per s).
            p1: Measured piston-side pressures (Pa), for the pressure-drop scaling.
            p2: Measured rod-side pressures (Pa).
        """
        op, on, lim, threshold, fp, fn = self._op_list, self._on_list, self.spool_limit, self.threshold, self._fp, self._fn
        out = []
        for k, x in enumerate(self._openings(velocity, p1, p2)):
            mag = abs(x)
            ov, fade = (op[k], fp[k]) if x >= 0.0 else (on[k], fn[k])
            if mag < fade:
                ov *= mag / fade
            sign = 1.0 if x > 0.0 else (-1.0 if x < 0.0 else (0.0 if x == 0.0 else x))  # np.sign (NaN stays)
            u = sign * (ov + (1.0 - ov) * mag)
            if threshold > 0.0 and mag <= threshold:
                u = 0.0
            out.append(min(max(u, -lim), lim))
        for group in self.shared:  # one valve section, one spool: the members' mean (issue 14)
            u = sum(out[k] for k in group) / len(group)
            for k in group:
                out[k] = u
        return np.array(out)


def compensation_for(
    boom: Boom,
    hydraulics: Hydraulics | None = None,
    pressure_scaling: bool = True,
    spool_limit: float = 1.0,
    threshold: float = 0.0,
) -> DeadbandCompensation:
    """The deadband compensation of a boom, from the valve overlap model in its URDF (overlaps and
    flow gains per direction).

    Args:
        boom: The boom (actuator areas, motor displacements).
        hydraulics: Its hydraulic parameters; read from the URDF when None.
        pressure_scaling: Scale with the measured metering-edge drop.
        spool_limit: Output saturation.
        threshold: Dead zone of the demand (fraction of the full-opening velocity).

    Raises:
        ModelError: The URDF lacks the hydraulic elements.
    """
    h = boom.hydraulics if hydraulics is None else hydraulics
    specs = []
    for k, _act in enumerate(boom.actuators):
        v = h.actuators[k].valve
        specs.append(
            ValveSpec(
                v.nominal_flow,
                v.nominal_pressure_drop,
                v.overlap_extend,
                v.overlap_retract,
                float(boom.area_1[k]),
                float(boom.area_2[k]),
                v.flow_gain_extend,
                v.flow_gain_retract,
            )
        )
    comp = DeadbandCompensation(
        specs, h.supply_pressure, h.tank_pressure, pressure_scaling, spool_limit=spool_limit, threshold=threshold
    )
    comp.shared = h.valve_groups()
    return comp
