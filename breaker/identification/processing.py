"""From a log to identification data: segments, zero-phase filtering, derivatives, torques.

A log is cut into segments of uniformly sampled, healthy samples: a time step longer than
``gap_factor`` nominal periods (or not increasing), a sample with a plant fault, the hammer
running or a non-finite value ends a segment, and the reason is reported. Within a segment
the encoder angles and the actuator forces ``f = p1 A1 - p2 A2`` are low-passed with the same
zero-phase Butterworth filter (``scipy.signal.sosfiltfilt``, so angles and torques keep their
relative timing), velocities and accelerations are central differences of the filtered angles,
joint torques are ``J_c^T f`` and the filter's edge transients are trimmed off. Rows whose
actuator moves slower than ``min_speed`` are masked: friction there is not Coulomb + viscous
(stiction, Stribeck dip); so are rows where a chamber of the actuator cavitates (reads below
``min_pressure_pa``), and rows within the filter's memory of such a sample, which the
low-pass has mixed with the friction reversal.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.signal

from breaker.errors import (
    IdentificationError,
    ModelError,
    require_count,
    require_flag,
    require_number,
)
from breaker.identification.log import ExperimentLog
from breaker.model import Boom


@dataclass(frozen=True)
class FilterSettings:
    """Signal processing settings.

    Attributes:
        cutoff_hz: Corner frequency of the zero-phase low-pass (Hz).
        order: Butterworth order (applied forwards and backwards: twice the attenuation).
        trim_s: Time cut off both ends of each segment after filtering (s).
        gap_factor: A time step longer than this many nominal periods is a gap.
        guard_periods: Rows closer than this many filter periods (``1 / cutoff_hz``) to a
            slow sample of an actuator are masked too.
        min_pressure_pa: Rows where a chamber of the actuator reads below this (cavitation,
            the sensor at its floor) are masked like slow ones (Pa).
        decimate: Keep every k-th filtered sample, k = fs / (4 cutoff): the filtered noise is
            correlated over about 1 / cutoff, so the kept rows are nearly independent and the
            least-squares standard deviations honest.
    """

    cutoff_hz: float = 4.0
    order: int = 4
    trim_s: float = 0.5
    gap_factor: float = 1.5
    guard_periods: float = 0.5
    decimate: bool = True
    min_pressure_pa: float = 1.0e5

    def __post_init__(self) -> None:
        def refuse(name: str, value: object, allowed: str) -> IdentificationError:
            return IdentificationError(f"option '{name}'", f"must be {allowed}, got {value!r}")

        require_number("cutoff_hz", self.cutoff_hz, lambda v: v > 0.0, "positive (Hz)", refuse)
        require_count("order", self.order, 1, refuse)
        if self.order > 10:
            raise refuse("order", self.order, "in 1..10")
        require_number("trim_s", self.trim_s, lambda v: v >= 0.0, ">= 0 (s)", refuse)
        require_number("gap_factor", self.gap_factor, lambda v: v > 1.0, "> 1", refuse)
        require_number("guard_periods", self.guard_periods, lambda v: v >= 0.0, ">= 0 (periods)", refuse)
        require_number("min_pressure_pa", self.min_pressure_pa, lambda v: v >= 0.0, ">= 0 (Pa)", refuse)
        require_flag("decimate", self.decimate, refuse)


@dataclass(frozen=True)
class IdentificationData:
    """Processed samples ready for the regressor.

    Attributes:
        time: Sample times (s), shape (N,).
        q: Filtered joint angles (rad), shape (N, n).
        v: Joint velocities (rad/s), shape (N, n).
        a: Joint accelerations (rad/s^2), shape (N, n).
        tau: Joint torques from pressures, ``J_c^T (p1 A1 - p2 A2)`` (N m), shape (N, n).
        jc: Actuator Jacobians, shape (N, m, n).
        row_mask: Whether row (sample, joint) is used, shape (N, n).
        segments: (start, end) times of the segments used (s).
        skipped: One message per part of the log left out, saying why.
    """

    time: np.ndarray
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    tau: np.ndarray
    jc: np.ndarray
    row_mask: np.ndarray
    segments: tuple[tuple[float, float], ...]
    skipped: tuple[str, ...]

    @property
    def c_dot(self) -> np.ndarray:
        """Stroke velocities (m/s, rad/s of a motor shaft), shape (N, m)."""
        out: np.ndarray = np.einsum("tkn,tn->tk", self.jc, self.v)
        return out


def default_min_speed(boom: Boom) -> np.ndarray:
    """Slowest stroke speed per actuator whose friction counts as Coulomb + viscous.

    Two Stribeck velocities of the URDF's nominal ``breaker:friction`` where it has them (the
    Stribeck excess has then decayed to ``e^-4``, under 2 % of it), else 5 % of the stroke speed
    at the joint's velocity limit.
    """
    jc = boom.state(boom.neutral()).J_c
    fallback = 0.05 * np.abs(jc) @ boom.v_max
    try:
        hyd = boom.hydraulics
    except ModelError:
        return np.asarray(fallback)
    return np.array([2.0 * a.friction.stribeck_velocity for a in hyd.actuators])


def split_segments(log: ExperimentLog, gap_factor: float = 1.5) -> tuple[list[tuple[int, int]], list[str], float]:
    """Index ranges ``[start, end)`` of healthy, uniformly sampled runs of the log.

    Returns:
        The ranges, one message per part left out, and the nominal period (s).

    Raises:
        IdentificationError: Fewer than two samples, or no positive time step.
    """
    t = log.time
    if t.size < 2:
        raise IdentificationError("log", f"has {t.size} samples, needs at least 2")
    dt_all = np.diff(t)
    positive = dt_all[dt_all > 0.0]
    if positive.size == 0:
        raise IdentificationError("log 'time'", "never increases")
    dt = float(np.median(positive))
    bad = (log.fault != "") | log.hammer_on
    finite = np.all(np.isfinite(log.q), axis=1) & np.all(np.isfinite(log.p1), axis=1) & np.all(
        np.isfinite(log.p2), axis=1
    )
    bad |= ~finite
    messages: list[str] = []
    # report the bad runs
    i = 0
    while i < t.size:
        if bad[i]:
            j = i
            while j < t.size and bad[j]:
                j += 1
            if log.fault[i] != "":
                why = f"plant fault {str(log.fault[i])!r}"
            elif log.hammer_on[i]:
                why = "hammer running (percussive forces are not in the model)"
            else:
                why = "non-finite sensor values"
            messages.append(f"skipped {t[i]:.3f}..{t[j - 1]:.3f} s ({j - i} samples): {why}")
            i = j
        else:
            i += 1
    breaks = np.flatnonzero((dt_all > gap_factor * dt) | (dt_all <= 0.0))
    for b in breaks:
        messages.append(
            f"gap in the log between {t[b]:.3f} s and {t[b + 1]:.3f} s "
            f"(step {dt_all[b]:.4g} s, nominal period {dt:.4g} s): segment split there"
        )
    cut = np.zeros(t.size, bool)
    cut[breaks + 1] = True
    ranges: list[tuple[int, int]] = []
    start: int | None = None
    for k in range(t.size):
        if bad[k] or cut[k]:
            if start is not None:
                ranges.append((start, k))
            start = None if bad[k] else k
        elif start is None:
            start = k
    if start is not None:
        ranges.append((start, t.size))
    return ranges, messages, dt


def prepare(
    boom: Boom,
    log: ExperimentLog,
    settings: FilterSettings | None = None,
    min_speed: np.ndarray | None = None,
) -> IdentificationData:
    """Cut, filter and differentiate a log, and compute joint torques from its pressures.

    Args:
        boom: The boom (actuator areas and J_c).
        log: The experiment.
        settings: Filter settings.
        min_speed: Per-actuator stroke speed below which rows are masked (m/s, rad/s of a
            motor shaft); :func:`default_min_speed` if None.

    Raises:
        IdentificationError: The log does not match the boom, or no segment is long enough.
    """
    settings = settings or FilterSettings()
    log.check_boom(boom.nq, len(boom.actuators))
    min_speed = default_min_speed(boom) if min_speed is None else np.asarray(min_speed, float)
    ranges, messages, dt = split_segments(log, settings.gap_factor)
    fs = 1.0 / dt
    if not settings.cutoff_hz < 0.5 * fs:
        raise IdentificationError(
            "option 'cutoff_hz'", f"{settings.cutoff_hz:g} Hz is not below the Nyquist frequency {0.5 * fs:g} Hz"
        )
    sos = scipy.signal.butter(settings.order, settings.cutoff_hz, fs=fs, output="sos")
    trim = round(settings.trim_s * fs)
    step = max(1, int(fs / (4.0 * settings.cutoff_hz))) if settings.decimate else 1
    half = max(1, round(settings.guard_periods * fs / settings.cutoff_hz / step))
    padlen = 3 * (2 * len(sos) + 1)
    need = max(padlen + 1, 2 * trim + 5)
    parts: list[dict[str, np.ndarray]] = []
    used: list[tuple[float, float]] = []
    for start, end in ranges:
        if end - start < need:
            messages.append(
                f"skipped {log.time[start]:.3f}..{log.time[end - 1]:.3f} s: segment of {end - start} samples "
                f"is shorter than the {need} the filter and trimming need"
            )
            continue
        t = log.time[start:end]
        qf = scipy.signal.sosfiltfilt(sos, log.q[start:end], axis=0)
        f = boom.piston_forces(log.p1[start:end], log.p2[start:end])
        # a chamber at the sensor's floor is cavitating: its pressure says little of the force
        low = (np.minimum(log.p1[start:end], log.p2[start:end]) < settings.min_pressure_pa)
        ff = scipy.signal.sosfiltfilt(sos, f, axis=0)
        v = np.gradient(qf, t, axis=0)
        a = np.gradient(v, t, axis=0)
        keep = slice(trim, len(t) - trim, step)
        qk = qf[keep]
        jc = np.stack([boom.state(qi).J_c for qi in qk])
        tau = np.einsum("tkn,tk->tn", jc, ff[keep])
        # rows within the filter's memory of a slow (friction reversal) sample are not Coulomb +
        # viscous either: the low-pass smears the friction jump over about 1 / cutoff
        c_dot = np.einsum("tkn,tn->tk", jc, v[keep])
        slow = (np.abs(c_dot) < min_speed) | low[keep]
        slow = slow.astype(float)
        kernel = np.ones(2 * half + 1)
        slow = np.stack([np.convolve(slow[:, k], kernel, mode="same") > 0 for k in range(slow.shape[1])], axis=1)
        parts.append({"t": t[keep], "q": qk, "v": v[keep], "a": a[keep], "tau": tau, "jc": jc, "slow": slow})
        used.append((float(t[keep][0]), float(t[keep][-1])))
    if not parts:
        raise IdentificationError(
            "log", "no usable segment: " + ("; ".join(messages) if messages else "it is too short")
        )
    cat = {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}
    slow = cat["slow"]  # (N, m)
    # a joint row is affected by actuator k's friction where J_c[k, joint] != 0
    touches = np.abs(cat["jc"]) > 1e-12  # (N, m, n)
    row_mask = ~np.any(slow[:, :, None] & touches, axis=1)
    return IdentificationData(
        cat["t"], cat["q"], cat["v"], cat["a"], cat["tau"], cat["jc"], row_mask, tuple(used), tuple(messages)
    )
