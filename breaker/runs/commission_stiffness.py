"""The oil-column stiffness step of ``breaker commission``: the effective bulk modulus.

With an actuator's valve shut (spool inside its overlap) the oil in each chamber is trapped:
whatever moves the piston compresses one column and expands the other, and mass conservation
ties the chamber pressures to the stroke ``c`` alone,
``dp_1 = -B A_1 dc / V_1`` and ``dp_2 = +B A_2 dc / V_2``, so the hydraulic force
``f = A_1 p_1 - A_2 p_2`` falls along the stroke with the slope of the oil-column stiffness
``k_h = B (A_1^2 / V_1 + A_2^2 / V_2)`` (Merritt, *Hydraulic Control Systems*, 1967, sec. 5.2;
N/m, N m/rad of a motor shaft). The slope holds whatever the masses, gravity, friction or the
other joints do, so the test needs neither the link masses (which commissioning does not
identify one by one) nor the load: a short spool pulse on the actuator (the others neutral) sets
the boom swinging on its columns and, after the spool has shut, the regression of ``f`` on
``c`` (with a constant and a slow drift for leakage) over the ringing gives ``k_h``. Two pulses,
out and back, bring the boom to where it started.

The measured stiffness over the model's ``A_1^2 / V_1 + A_2^2 / V_2`` (the URDF's dead volumes
and the stroke) is the actuator's effective modulus ``B_k``: oil, entrained air, hose walls and
any volume error the URDF has, as the controller's model of the columns
(:func:`~breaker.control.stability.hydraulic_stiffness`) must carry them. The URDF has one
``bulk_modulus``; the one written is the harmonic mean of the ``B_k`` weighted by each
actuator's share of the tool's vertical compliance ``C_zz`` at the test posture, the value that
makes the model's ``C_zz`` (what the catch after a break feeds forward and the lunge follows)
equal the measured one. The ringing's frequency is reported beside the model's closed-form
column modes (:func:`~breaker.control.stability.break_release`) as a check.

The first pulse also gives the response delay (:func:`response_delay`): whole control periods
from the command to the first force sample beyond the rest's spread, the command path's transport
delay, the valve's opening and the sensors' delay together. It is reported, not written: the
three are not separable from the sensors' side, and the URDF's ``command_delay`` is the path's
alone.

An actuator whose stroke hardly moved (less than ``stiffness_min_counts`` encoder counts) or whose
fit explains too little of the force (``stiffness_min_r2``) is not used; one whose modulus lies
outside ``[bulk_min_pa, bulk_max_pa]`` (a negative slope among them) is refused
(:class:`~breaker.errors.ImplausibleValue`). If no actuator gives a usable fit the URDF keeps
its modulus and the report says why.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from breaker.control.stability import break_release, hydraulic_stiffness
from breaker.errors import ImplausibleValue, InvalidParameter
from breaker.model import Boom
from breaker.runs.commission_steps import Driver, wait_rest
from breaker.signals import SensorSample


@dataclass(frozen=True)
class StiffnessSettings:
    """How the stiffness test drives the boom and what it accepts.

    Attributes:
        pulse_open: Spool opening beyond the measured overlap during a pulse (fraction of travel).
        pulse_s: Pulse length (s).
        skip_s: Time after the spool is commanded shut that the fit leaves out (s): command and
            sensor delays and the spool's travel back into its overlap.
        ring_s: Length of the fitted window after each pulse (s).
        baseline_s: Neutral time before the first pulse whose force spread the response delay
            is read against (s).
        min_counts: Least stroke range over the window, in encoder counts of the joint, for a fit.
        min_r2: Least share of the hydraulic force's variance the fit must explain.
        bulk_min_pa: Lowest plausible effective modulus (Pa): oil with much air in long hoses.
        bulk_max_pa: Highest plausible effective modulus (Pa): degassed mineral oil in steel
            lines is 1.5-1.9 GPa.
        encoder_rad: One encoder count (rad), for ``min_counts``.
    """

    pulse_open: float = 0.3
    pulse_s: float = 0.2
    skip_s: float = 0.12
    ring_s: float = 1.0
    baseline_s: float = 0.2
    min_counts: float = 8.0
    min_r2: float = 0.8
    bulk_min_pa: float = 1.0e8
    bulk_max_pa: float = 2.5e9
    encoder_rad: float = 3.8e-4

    def __post_init__(self) -> None:
        for name in ("pulse_s", "skip_s", "ring_s", "baseline_s", "min_counts", "bulk_min_pa", "encoder_rad"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise InvalidParameter(name, v, "finite and positive")
        if not 0.0 < self.pulse_open < 0.5:
            raise InvalidParameter("pulse_open", self.pulse_open, "in (0, 0.5) (fraction of spool travel)")
        if not 0.0 < self.min_r2 < 1.0:
            raise InvalidParameter("min_r2", self.min_r2, "in (0, 1)")
        if not self.bulk_min_pa < self.bulk_max_pa:
            raise InvalidParameter("bulk_max_pa", self.bulk_max_pa, f"above bulk_min_pa {self.bulk_min_pa:g} Pa")


@dataclass(frozen=True)
class ColumnFit:
    """The fit of the hydraulic force on the stroke over a shut-valve window.

    Attributes:
        stiffness: ``k_h = -df/dc`` (N/m; N m/rad of a motor shaft).
        stiffness_std: Its standard deviation.
        r2: Share of the force's variance explained.
        stroke_range: Peak-to-peak stroke over the windows (m; rad).
    """

    stiffness: float
    stiffness_std: float
    r2: float
    stroke_range: float


def fit_column(windows: list[tuple[np.ndarray, np.ndarray, np.ndarray]]) -> ColumnFit:
    """``k_h`` from shut-valve windows of (time (s), stroke (m; rad), force ``A1 p1 - A2 p2`` (N; N m)).

    Each window has its own constant and linear drift (leakage, a different trapped mass of
    oil); the compliance ``dc/df = -1 / k_h`` is common. The stroke is regressed on the force,
    not the other way round: the encoder's counts (a few per millimetre of a cylinder's ringing)
    are the larger error, and an error in the regressor would bias the slope toward zero (by
    ``q^2 / 12`` over the stroke's variance, 5-7 % at 14 bits a turn), one in the regressand
    does not.

    Raises:
        InvalidParameter: Fewer samples than unknowns, or a force that does not vary.
    """
    cols, rhs, strokes = [], [], []
    n_win = len(windows)
    for i, (t, c, f) in enumerate(windows):
        block = np.zeros((len(t), 1 + 2 * n_win))
        block[:, 0] = f
        block[:, 1 + 2 * i] = 1.0
        block[:, 2 + 2 * i] = t - t[0]
        cols.append(block)
        rhs.append(c)
        strokes.append(c)
    a, b = np.vstack(cols), np.concatenate(rhs)
    if a.shape[0] <= a.shape[1]:
        raise InvalidParameter("windows", a.shape[0], f"more than {a.shape[1]} samples")
    x, *_ = np.linalg.lstsq(a, b, rcond=None)
    if x[0] == 0.0:
        raise InvalidParameter("windows", 0.0, "a force that varies with the stroke")
    res = b - a @ x
    dof = a.shape[0] - a.shape[1]
    sigma2 = float(res @ res) / dof
    cov = sigma2 * np.linalg.pinv(a.T @ a)
    # variance explained beyond the windows' own constants and drifts
    base = np.delete(a, 0, axis=1)
    xb, *_ = np.linalg.lstsq(base, b, rcond=None)
    rb = b - base @ xb
    total = float(rb @ rb)
    r2 = 1.0 - float(res @ res) / total if total > 0.0 else 0.0
    k = -1.0 / float(x[0])
    k_std = math.sqrt(max(cov[0, 0], 0.0)) / float(x[0]) ** 2
    return ColumnFit(k, float(k_std), r2, float(np.ptp(np.concatenate(strokes))))


def ringing_frequency(t: np.ndarray, c: np.ndarray) -> float:
    """The ringing's angular frequency (rad/s) from the mean interval of the detrended stroke's
    zero crossings; nan with fewer than three crossings."""
    t, c = np.asarray(t, float), np.asarray(c, float)
    d = c - np.polyval(np.polyfit(t - t[0], c, 1), t - t[0])
    s = np.signbit(d)
    idx = np.flatnonzero(s[1:] != s[:-1])
    if idx.size < 3:
        return float("nan")
    # linear interpolation of each crossing
    tc = t[idx] - d[idx] * (t[idx + 1] - t[idx]) / (d[idx + 1] - d[idx])
    half = float(np.mean(np.diff(tc)))
    return math.pi / half


@dataclass(frozen=True)
class StiffnessMeasurement:
    """One actuator's oil columns measured.

    Attributes:
        actuator: The actuator's name.
        fit: The force-on-stroke fit (None: the pulse did not move the stroke enough).
        modulus: The effective modulus ``B_k = k_h / (A1^2/V1 + A2^2/V2)`` (Pa), nan unused.
        modulus_std: Its standard deviation (Pa).
        omega: The ringing's frequency (rad/s), nan when it did not ring.
        weight: Its share of the tool's vertical compliance at the test posture.
        note: Why it was not used, or "".
        delay_s: The pulse's :func:`response_delay` (s): command path, valve and sensors.
    """

    actuator: str
    fit: ColumnFit | None
    modulus: float
    modulus_std: float
    omega: float
    weight: float
    note: str
    delay_s: float = float("nan")

    @property
    def used(self) -> bool:
        """Whether the modulus enters the boom's."""
        return math.isfinite(self.modulus)


@dataclass(frozen=True)
class StiffnessResult:
    """The oil-column test of all actuators.

    Attributes:
        nominal_modulus: The URDF's ``bulk_modulus`` (Pa).
        modulus: The effective modulus written (Pa); the nominal when nothing was usable.
        identified: Whether any actuator gave it.
        actuators: Per actuator, actuator order.
        model_omega: The calibrated model's column modes at the test posture (rad/s).
    """

    nominal_modulus: float
    modulus: float
    identified: bool
    actuators: tuple[StiffnessMeasurement, ...]
    model_omega: tuple[float, ...]

    @property
    def response_delay_s(self) -> float:
        """The median of the actuators' response delays (s); nan if none answered. One
        actuator's force can move early with another joint's coupled ringing (x88_540r's tilt
        answered 70 ms after its command whatever the command delay): the median is the figure."""
        d = [m.delay_s for m in self.actuators if math.isfinite(m.delay_s)]
        return float(np.median(d)) if d else float("nan")


def _vertical_shares(boom: Boom, q: np.ndarray) -> np.ndarray:
    """Each actuator's share of the tool's vertical column compliance at ``q`` (sums to 1)."""
    s = boom.state(q)
    kh = hydraulic_stiffness(boom, s.strokes, boom.hydraulics)
    row = s.J_task[2] @ np.linalg.pinv(s.J_c)
    part = row**2 / kh
    total = float(part.sum())
    return part / total if total > 0.0 else np.full(len(kh), 1.0 / len(kh))


def _force(boom: Boom, k: int, s: SensorSample) -> float:
    return float(boom.area_1[k]) * float(s.p1[k]) - float(boom.area_2[k]) * float(s.p2[k])


def pulse_test(
    drv: Driver, boom: Boom, k: int, sign: int, overlaps: tuple[float, float], settings: StiffnessSettings,
) -> tuple[list[tuple[np.ndarray, np.ndarray, np.ndarray]], float, float]:
    """Pulse valve ``k`` out (``sign``) and back, each followed by a shut-valve window.

    ``overlaps`` are the measured (extend, retract) overlaps. Returns the windows (time, stroke,
    force), the ringing frequency of the first (rad/s, nan if none) and the first pulse's
    :func:`response_delay` (s).

    Raises:
        CommissioningError: The guard stopped the boom (the valves are then neutral).
    """
    dt = drv.plant.control_period
    wait_rest(drv, drv.guard.settings)
    rest = np.array([_force(boom, k, r) for r in drv.hold(settings.baseline_s)])
    windows = []
    omega = delay = float("nan")
    for side in (sign, -sign):
        spool = np.zeros(drv.n)
        spool[k] = side * (overlaps[0 if side > 0 else 1] + settings.pulse_open)
        answer = [drv.cycle(spool) for _ in range(max(1, round(settings.pulse_s / dt)))]
        answer += drv.hold(settings.skip_s)
        if side == sign:
            delay = response_delay(rest, np.array([_force(boom, k, r) for r in answer]), dt)
        rows = drv.hold(settings.ring_s)
        t = np.array([r.time for r in rows])
        c = np.array([boom.strokes(np.asarray(r.q, float))[k] for r in rows])
        f = np.array([_force(boom, k, r) for r in rows])
        windows.append((t, c, f))
        if not math.isfinite(omega):
            omega = ringing_frequency(t, c)
    return windows, omega, delay


def response_delay(rest: np.ndarray, answer: np.ndarray, dt: float) -> float:
    """Time (s) from the first pulse command to the first force sample beyond the rest's
    trend (the line through the rest samples, extended) by more than six standard deviations
    of the rest about it and 5 % of the answer's swing: whole control periods ``dt`` of the
    command path, the valve's opening and the sensors together; nan if none."""
    rest = np.asarray(rest, float)
    n = len(rest)
    i = np.arange(n, dtype=float)
    slope, icpt = np.polyfit(i, rest, 1) if n > 2 else (0.0, float(np.mean(rest)))
    spread = float(np.std(rest - (slope * i + icpt)))
    trend = slope * (n + np.arange(len(answer), dtype=float)) + icpt
    dev = np.abs(np.asarray(answer, float) - trend)
    limit = max(6.0 * spread, 0.05 * float(dev.max(initial=0.0)))
    hit = np.flatnonzero(dev > limit)
    return float(hit[0] * dt) if hit.size else float("nan")


def stiffness_test(
    drv: Driver, boom: Boom, sides: tuple[int, ...], overlaps: tuple[tuple[float, float], ...],
    settings: StiffnessSettings | None = None,
) -> StiffnessResult:
    """The oil-column test of every actuator of ``boom`` (the model calibrated so far).

    Args:
        drv: The driver (guarded plant).
        boom: The model whose volumes and areas the moduli refer to.
        sides: Per actuator, the pulse's first direction (+1 extend, -1 retract).
        overlaps: Per actuator, the measured (extend, retract) overlaps.
        settings: The test's bounds.

    Raises:
        CommissioningError: The guard stopped the boom (the valves are then neutral).
        ImplausibleValue: An actuator's modulus is outside ``[bulk_min_pa, bulk_max_pa]``.
    """
    st = settings or StiffnessSettings()
    b_nom = float(boom.hydraulics.bulk_modulus)
    q0 = np.asarray(drv.sample.q, float)
    shares = _vertical_shares(boom, q0)
    out = []
    for k, name in enumerate(boom.actuator_names):
        drv.step_name = f"oil columns {name}"
        windows, omega, delay = pulse_test(drv, boom, k, sides[k], overlaps[k], st)
        fit = fit_column(windows)
        c_mid = float(np.mean(np.concatenate([w[1] for w in windows])))
        strokes = boom.strokes(q0).copy()
        strokes[k] = c_mid
        geometric = float(hydraulic_stiffness(boom, strokes, boom.hydraulics)[k]) / b_nom
        j = boom.joint_names.index(boom.actuators[k].joint)
        counts = fit.stroke_range / (abs(float(boom.state(q0).J_c[k, j])) * st.encoder_rad)
        note = ""
        if counts < st.min_counts:
            note = f"stroke moved {counts:.1f} encoder counts, fewer than {st.min_counts:g}"
        elif fit.r2 < st.min_r2:
            note = f"fit explains {fit.r2:.2f} of the force, less than {st.min_r2:g}"
        modulus = modulus_std = float("nan")
        if not note:
            modulus, modulus_std = fit.stiffness / geometric, fit.stiffness_std / geometric
            if not st.bulk_min_pa <= modulus <= st.bulk_max_pa:
                raise ImplausibleValue(f"{name} effective bulk modulus (Pa)", modulus, st.bulk_min_pa, st.bulk_max_pa)
        out.append(StiffnessMeasurement(name, fit, modulus, modulus_std, omega, float(shares[k]), note, delay))
    return combine(boom, tuple(out), q0)


def combine(boom: Boom, measured: tuple[StiffnessMeasurement, ...], q: np.ndarray) -> StiffnessResult:
    """The boom's modulus: the harmonic mean of the used actuators' weighted by their shares
    of ``C_zz`` (re-normalised over those used); the nominal if none is used."""
    b_nom = float(boom.hydraulics.bulk_modulus)
    used = [m for m in measured if m.used]
    weight = sum(m.weight for m in used)
    if not used or weight <= 0.0:
        modulus, identified = b_nom, False
    else:
        modulus = weight / sum(m.weight / m.modulus for m in used)
        identified = True
    hyd = replace(boom.hydraulics, bulk_modulus=modulus)
    omega = break_release(boom, np.asarray(q, float), 0.0, hyd).omega
    return StiffnessResult(b_nom, float(modulus), identified, measured, omega)
