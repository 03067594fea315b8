"""Plausibility of the pressure transducers beyond their range: an offset at standby, a frozen value.

Two faults a range check cannot see, both inside the plausible range and behind a healthy
frame (live alive counter, right CRC):

* **Offset at standby.** With the valves shut and the boom still, every actuator's pressure
  force holds the gravity load: ``p_A A_A - p_B A_B = f_g(q)``, ``f_g`` the model's gravity
  torques mapped through the actuators (:meth:`~breaker.model.Boom.actuator_forces`). The
  residual, averaged over the last ``CanConfig.standby_min_samples`` samples of a still boom,
  may be at most
  ``z sigma_f / sqrt(n) + u |f_g| + F_static + A_A offset_limit``: the transducers' noise
  (``sigma_f = sqrt((A_A sigma_A)^2 + (A_B sigma_B)^2)``, ``z`` = 5), the model's uncertainty
  (``CanConfig.gravity_uncertainty``, a fraction of the load: mass and centre-of-mass errors),
  the seals' static friction that can hold part of the load, and the offset accepted as a
  transducer's ordinary one (``CanConfig.offset_limit_pa``). Checked for cylinders away from
  their end stops (within ``STOP_MARGIN_M`` a stop may carry load); not for motors, whose gear
  play and brake hold whatever pressure a stop trapped. A chamber reading below the tank
  pressure by more than ``z sigma + offset_limit`` (the anti-cavitation valves refill it) is
  an offset too, with no model needed. Policy: every standby check's residuals are logged as
  the offset they amount to on either chamber (:attr:`Plausibility.standby_offsets`); beyond the
  bound the driver refuses to go on (a fault: safe state, the valves cannot be enabled). They
  are not compensated: one force equation per actuator cannot tell which of its two
  transducers is off.
* **Frozen value.** A live transducer's reading carries its noise (``SensorNoise``, Pa, one
  standard deviation, a DBC signal attribute; ``CanConfig.pressure_noise_pa`` where the DBC
  gives none). Over a window of ``n`` fresh readings the noise estimate
  ``s^2 = sum (x_k - x_{k-1})^2 / (2 (n - 1))`` (differences: the slow motion of the signal
  drops out) below ``(frozen_noise_fraction sigma)^2`` is a frozen value. For white noise
  ``sum d^2 / (3 sigma^2)`` is about chi-square with ``2 (n - 1) / 3`` degrees of freedom
  (Satterthwaite), so with the defaults (n = 50, fraction 0.1) a live sensor whose noise is
  a third of its nominal one raises it with probability ~1e-14 per window. Signals whose
  quantum exceeds twice their noise are not checked (a still reading may be legitimately
  constant), said once in the log.
"""

from __future__ import annotations

import itertools
import logging
import math
from collections import deque

import numpy as np

from breaker.errors import ModelError
from breaker.model import Cylinder
from breaker.plants.can.config import CanConfig
from breaker.plants.can.database import CanDatabase

log = logging.getLogger(__name__)

#: Standard deviations of noise a standby residual may hold.
Z_NOISE = 5.0
#: The boom is still while every joint a cylinder drives stays this close to the window's first
#: sample (rad; plus two encoder counts): a few millimetres at the tool, whose inertia is nil.
STILL_ANGLE = 2e-3
#: Settled: the residual's spread over the window within this many noise deviations, plus
#: ``SETTLED_LOAD`` of the gravity load (a boom ringing after a stop swings far more).
SETTLED_NOISE = 8.0
SETTLED_LOAD = 0.02
#: A cylinder this close to an end of its stroke may rest on the stop: no gravity check (m).
STOP_MARGIN_M = 0.01
#: Attribute of a pressure signal giving its transducer's noise (Pa, one standard deviation).
NOISE_ATTRIBUTE = "SensorNoise"


def signal_noise(db: CanDatabase, message: str, signal: str, default: float | None) -> float | None:
    """A signal's transducer noise (Pa): its DBC ``SensorNoise``, else ``default``."""
    sig = db.message(message).get_signal_by_name(signal)
    attr = sig.dbc.attributes.get(NOISE_ATTRIBUTE) if sig.dbc is not None else None
    if attr is not None and float(attr.value) > 0.0:
        return float(attr.value)
    return default


class Plausibility:
    """The standby offset check and the frozen-value check, fed once per cycle.

    Args:
        database: The boom's message database (its boom gives areas, gravity, friction).
        config: ``gravity_uncertainty``, ``offset_limit_pa``, ``frozen_window``,
            ``frozen_noise_fraction``, ``pressure_noise_pa``.

    Attributes:
        standby_offsets: Of the newest standby check, per actuator name: the mean force
            residual (N; N m) and the offset it amounts to on chamber A and on chamber B (Pa).
        checked: Standby checks done (cycles).
    """

    def __init__(self, database: CanDatabase, config: CanConfig):
        self.db = db = database
        self.cfg = config
        boom = db.boom
        self._a1 = np.array(boom.area_1, dtype=float)
        self._a2 = np.array(boom.area_2, dtype=float)
        m = self._a1.size
        noise = [signal_noise(db, msg, sig, config.pressure_noise_pa) for msg, sig in db.p1_signals + db.p2_signals]
        self._sigma = np.array([0.0 if s is None else s for s in noise])
        try:
            self._static = np.array([float(a.friction.static) for a in boom.hydraulics.actuators])
            self._tank = float(boom.hydraulics.tank_pressure)
        except ModelError:  # a boom without hydraulics: no friction allowance, no tank check
            self._static = np.zeros(m)
            self._tank = -math.inf
        self._cyl = np.array([isinstance(a, Cylinder) for a in boom.actuators])
        #: Joints whose stillness counts: those a cylinder drives (a motor's joint, a slew on
        #: its gear play, may swing slowly: the model's gravity follows the configuration, and
        #: the inertia of so slow a swing is negligible).
        self._still = np.zeros(boom.nq, dtype=bool)
        self._still[[a.index for a in boom.actuators if isinstance(a, Cylinder)]] = True
        self._lower = np.array([float(a.lower) for a in boom.actuators]) + STOP_MARGIN_M
        self._upper = np.array([float(a.upper) for a in boom.actuators]) - STOP_MARGIN_M
        self._names = [f"{msg}.{sig}" for msg, sig in db.p1_signals + db.p2_signals]
        quanta = [abs(db.message(msg).get_signal_by_name(sig).scale) for msg, sig in db.p1_signals + db.p2_signals]
        self._frozen_on = [s > 0.0 and s >= 0.5 * q for s, q in zip(self._sigma, quanta, strict=True)]
        for name, s, q, on in zip(self._names, self._sigma, quanta, self._frozen_on, strict=True):
            if not on:
                log.info("frozen-value check off for %s: noise %.3g Pa against a quantum of %.3g Pa", name, s, q)
        self._window: list[deque[float]] = [deque(maxlen=config.frozen_window) for _ in self._names]
        self._resid: deque[np.ndarray] = deque(maxlen=config.standby_min_samples)
        self._press: deque[np.ndarray] = deque(maxlen=config.standby_min_samples)
        self._q0: np.ndarray | None = None
        self._logged = False
        self.standby_offsets: dict[str, tuple[float, float, float]] = {}
        self.checked = 0

    # ------------------------------------------------------------ frozen value
    def frozen(self, p: np.ndarray, fresh: np.ndarray) -> str | None:
        """Take this cycle's pressures (A then B, Pa; ``fresh``: answered this cycle's SYNC);
        the reason when one has lost its noise."""
        n = self.cfg.frozen_window
        floor = self.cfg.frozen_noise_fraction
        for i, (x, ok) in enumerate(zip(p.tolist(), fresh.tolist(), strict=True)):
            if not (ok and self._frozen_on[i] and math.isfinite(x)):
                continue
            w = self._window[i]
            w.append(x)
            if len(w) < n:
                continue
            v = list(w)
            s2 = sum((b - a) ** 2 for a, b in itertools.pairwise(v)) / (2 * (n - 1))
            limit = floor * self._sigma[i]
            if s2 < limit * limit:
                return (
                    f"{self._names[i]} frozen: its noise over the last {n} readings is {math.sqrt(s2):.3g} Pa, "
                    f"below {floor} x the transducer's {self._sigma[i]:.3g} Pa (a stuck value behind a live frame)"
                )
        return None

    # ------------------------------------------------------------ offset at standby
    def end_standby(self) -> None:
        """Standby is over (valves enabled, or the boom moved): the averages start afresh."""
        self._resid.clear()
        self._press.clear()
        self._q0 = None
        self._logged = False

    def standby(
        self, q: np.ndarray, p1: np.ndarray, p2: np.ndarray, counts: np.ndarray, at_boot: bool = False
    ) -> str | None:
        """One standby sample (valves shut long enough): the reason when a transducer is off.

        The verdict waits for ``CanConfig.standby_min_samples`` samples of a still boom whose
        residual has settled (a boom ringing after a stop holds pressures that are not its
        gravity load); at boot (no
        valve command was ever enabled: the boom stands since the nodes were reset) the first
        sample is judged, so that a bad transducer is found before the valves are enabled.

        Args:
            q: Joint angles (rad).
            p1: Chamber A pressures (Pa).
            p2: Chamber B pressures (Pa).
            counts: Each encoder's count (rad): the boom is still while every joint a cylinder
                drives stays within ``STILL_ANGLE`` and two counts of the window's first sample.
            at_boot: No valve command was enabled yet.
        """
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(p1)) and np.all(np.isfinite(p2))):
            return None
        still = 2.0 * counts + STILL_ANGLE
        moved = np.abs(q - self._q0) > still if self._q0 is not None else self._still
        if np.any(moved & self._still):
            self.end_standby()  # moving: a still boom is needed
            self._q0 = q.copy()
        boom = self.db.boom
        fg = boom.actuator_forces(q, boom.gravity(q))
        self._resid.append(self._a1 * p1 - self._a2 * p2 - fg)
        self._press.append(np.concatenate([p1, p2]))
        self.checked += 1
        n = len(self._resid)
        r = np.mean(self._resid, axis=0)
        m = self._a1.size
        s1, s2 = self._sigma[:m], self._sigma[m:]
        sigma_f = np.hypot(self._a1 * s1, self._a2 * s2)
        limit = self.cfg.offset_limit_pa
        tol = Z_NOISE * sigma_f / math.sqrt(n) + self.cfg.gravity_uncertainty * np.abs(fg) + self._static + self._a1 * limit
        names = boom.actuator_names
        self.standby_offsets = {
            a: (float(r[k]), float(r[k] / self._a1[k]), float(-r[k] / self._a2[k])) for k, a in enumerate(names)
        }
        if n < self.cfg.standby_min_samples and not at_boot:
            return None
        c = boom.strokes_closed_form(q)
        checked = self._cyl & (c > self._lower) & (c < self._upper)
        spread = np.ptp(np.array(self._resid), axis=0)
        if np.any(checked & (spread > SETTLED_NOISE * sigma_f + SETTLED_LOAD * np.abs(fg))):
            return None  # still ringing
        if not self._logged:
            self._logged = True
            log.info(
                "standby pressure check: %s",
                "; ".join(f"{a} residual {v[0]:.0f} (A {v[1] / 1e5:+.2f} bar or B {v[2] / 1e5:+.2f} bar)"
                          for a, v in self.standby_offsets.items()),
            )
        for k in np.flatnonzero(checked & (np.abs(r) > tol)):
            a = names[k]
            return (
                f"pressure transducers of actuator '{a}' implausible at standby: the pressure force "
                f"{r[k] + fg[k]:.0f} against the gravity load {fg[k]:.0f} (residual {r[k]:.0f}, at most {tol[k]:.0f}): "
                f"an offset of {r[k] / self._a1[k] / 1e5:+.1f} bar on A or {-r[k] / self._a2[k] / 1e5:+.1f} bar on B"
            )
        pm = np.mean(self._press, axis=0)
        allowed = Z_NOISE * self._sigma / math.sqrt(n) + limit
        for i in np.flatnonzero(pm < self._tank - allowed):
            return (
                f"{self._names[i]} reads {pm[i] / 1e5:.2f} bar at standby, below the tank pressure "
                f"{self._tank / 1e5:.2f} bar by more than {allowed[i] / 1e5:.2f} bar (a negative offset)"
            )
        return None
