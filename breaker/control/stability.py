"""Coupled stability of a target impedance and an environment (thesis 3.1.3).

An environment is the impedance ``Z_E(s) = m_e s^2 + b_e s + k_e`` (force from penetration).
The ideal coupled characteristic polynomial is ``m_d s^2 + (b_d + b_e) s + (k_d + k_e)``
(an ideal inner loop, G_P = 1, S_P = 0). With the inner position loop modelled as a filtered P
on a velocity-source actuator, ``G_P = K / (tau s^2 + s + K)``, and the position-controlled
plant's own compliance ``c_h`` (m/N) at the tool, the realised admittance is
``Y = G_P Z_T^-1 + S_P c_h`` and the coupled poles are the roots of ``den(Y) + Z_E num(Y)``.

The valves are not ideal velocity sources under load: a load pressure lowers the meter-in drop
(``Q = K_v x sqrt(dp)``: ``dQ/dp = -Q / (2 dp)``, the flow-pressure coefficient) and the pistons
leak, so a force ``F`` on the tool lets the position-controlled boom yield at ``D F`` (m/s,
``D`` in m/(N s), :attr:`InnerLoop.flow_damping`). With ``s x_v = C (x_ref - x) + D F`` and
``x = x_v + c_h F``, ``x = G_P x_ref + S_P (c_h + D / s) F``: the realised admittance gets
``(tau s + 1)(c_h s + D) / (tau s^2 + s + K)`` in place of ``S_P c_h``, a damper in series with
the oil columns that drains the force loop's energy.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from breaker.control.impedance import TargetImpedance
from breaker.errors import InvalidParameter, UnstableImpedance
from breaker.model import Boom, Cylinder
from breaker.model.hydraulics import Hydraulics

P = np.polynomial.polynomial  # coefficients lowest power first inside this module


@dataclass(frozen=True)
class Environment:
    """A linear environment ``m_e s^2 + b_e s + k_e``.

    Attributes:
        mass: m_e (kg), >= 0.
        damping: b_e (N s/m), >= 0.
        stiffness: k_e (N/m), >= 0.
    """

    mass: float = 0.0
    damping: float = 0.0
    stiffness: float = 0.0

    def __post_init__(self) -> None:
        for name in ("mass", "damping", "stiffness"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise InvalidParameter(name, v, "finite and non-negative (a passive environment)")

    def poly(self) -> np.ndarray:
        """Coefficients, lowest power first."""
        return np.array([self.stiffness, self.damping, self.mass])


@dataclass(frozen=True)
class InnerLoop:
    """A model of the inner position loop along one Cartesian axis.

    Attributes:
        gain: Filtered-P loop gain K (1/s).
        tau: Filter time constant (s).
        compliance: Compliance of the position-controlled boom at the tool (m/N), the S_P P term.
        force_lag: Time constant of the low-pass on the force the admittance is fed (s); 0 for
            none. The oil columns' compliance sees the force itself, the admittance the filtered
            force: ``Y = G_P Z_T^-1 / (T_f s + 1) + S_P c_h``.
        flow_damping: The position-controlled boom's yield rate per unit tool force (m/(N s)):
            the valves' flow-pressure coefficient and the pistons' leakage seen at the tool
            (per actuator ``(K_c + C_L) / A^2``, mapped to the tool like the compliance); 0 for
            ideal velocity sources.
    """

    gain: float
    tau: float
    compliance: float = 0.0
    force_lag: float = 0.0
    flow_damping: float = 0.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.gain) and self.gain > 0.0):
            raise InvalidParameter("gain", self.gain, "finite and positive (1/s)")
        if not (math.isfinite(self.tau) and self.tau > 0.0):
            raise InvalidParameter("tau", self.tau, "finite and positive (s)")
        if not (math.isfinite(self.compliance) and self.compliance >= 0.0):
            raise InvalidParameter("compliance", self.compliance, "finite and non-negative (m/N)")
        if not (math.isfinite(self.force_lag) and self.force_lag >= 0.0):
            raise InvalidParameter("force_lag", self.force_lag, "finite and non-negative (s)")
        if not (math.isfinite(self.flow_damping) and self.flow_damping >= 0.0):
            raise InvalidParameter("flow_damping", self.flow_damping, "finite and non-negative (m/(N s))")

    def closed_loop(self) -> tuple[np.ndarray, np.ndarray]:
        """G_P = K / (tau s^2 + s + K): (num, den), lowest power first."""
        return np.array([self.gain]), np.array([self.gain, 1.0, self.tau])

    def sensitivity(self) -> tuple[np.ndarray, np.ndarray]:
        """S_P = (tau s^2 + s) / (tau s^2 + s + K)."""
        return np.array([0.0, 1.0, self.tau]), np.array([self.gain, 1.0, self.tau])


def realised_admittance(impedance: TargetImpedance, inner: InnerLoop | None = None) -> tuple[np.ndarray, np.ndarray]:
    """The realised admittance x / F_ext (m/N) as (num, den), highest power first.

    ``Z_T^-1`` itself when ``inner`` is None (ideal inner loop).
    """
    za_num = np.array([1.0])
    za_den = np.array([impedance.stiffness, impedance.damping, impedance.mass])
    if inner is None:
        return za_num[::-1], za_den[::-1]
    g_num, g_den = inner.closed_loop()
    s_num, _ = inner.sensitivity()
    # G_P Z^-1 / (T_f s + 1) + S_P (c_h + D / s), both over g_den (= s_den) z_den (T_f s + 1);
    # S_P (c_h + D / s) = (tau s + 1)(c_h s + D) / g_den
    lag = np.array([1.0, inner.force_lag])
    if inner.flow_damping == 0.0:
        yielding = inner.compliance * P.polymul(P.polymul(s_num, za_den), lag)
    else:
        d, c, tau = inner.flow_damping, inner.compliance, inner.tau
        yielding = P.polymul(P.polymul(np.array([d, c + tau * d, tau * c]), za_den), lag)
    num = P.polyadd(P.polymul(g_num, za_num), yielding)
    den = P.polymul(P.polymul(g_den, za_den), lag)
    return np.trim_zeros(num, "b")[::-1], np.trim_zeros(den, "b")[::-1]


def coupled_poles(impedance: TargetImpedance, environment: Environment, inner: InnerLoop | None = None) -> np.ndarray:
    """Poles (1/s) of the target impedance (realised with ``inner``) coupled to ``environment``."""
    if inner is None:
        char = np.array(
            [impedance.stiffness + environment.stiffness, impedance.damping + environment.damping, impedance.mass + environment.mass]
        )
    else:
        num, den = realised_admittance(impedance, inner)
        char = P.polyadd(den[::-1], P.polymul(environment.poly(), num[::-1]))
    char = np.trim_zeros(char, "b")
    return np.asarray(P.polyroots(char))


def damping_ratio(poles: np.ndarray) -> float:
    """The smallest damping ratio ``-Re p / |p|`` of ``poles`` (1; negative when unstable)."""
    p = np.asarray(poles)
    p = p[np.abs(p) > 0.0]
    return float(np.min(-p.real / np.abs(p))) if p.size else 1.0


def task_gain(j_task: np.ndarray, j_c: np.ndarray, gains: Sequence[float], axis: int = 2) -> float:
    """The position loop's gain (1/s) along one task axis (0..3: x, y, z, pitch).

    Each actuator drives its stroke error at its own gain, ``c_dot = K c_err``; a task error
    ``e`` along ``axis`` is the joint error ``J_task^+ e``, so the task rate along the axis is
    ``e_a^T J_task J_c^+ diag(K) J_c J_task^+ e_a`` (``J_c^+`` shares a joint's rate among the
    cylinders that drive it). Equal gains give that gain.
    """
    e = np.zeros(j_task.shape[0])
    e[axis] = 1.0
    q_err = np.linalg.pinv(j_task) @ e
    rate = j_task @ (np.linalg.pinv(j_c) @ (np.asarray(gains, float) * (j_c @ q_err)))
    return float(rate[axis])


def is_stable(poles: np.ndarray, margin: float = 0.0) -> bool:
    """All poles with real part below ``-margin`` (1/s)."""
    return bool(np.all(np.real(poles) < -margin))


@dataclass(frozen=True)
class WorstEnvironment:
    """Result of the worst-environment test.

    Attributes:
        stable_masses: Stable against every pure mass in the sweep.
        stable_springs: Stable against every pure spring in the sweep.
        max_stable_stiffness: Largest swept spring (N/m) below which every spring is stable.
        max_stable_mass: Largest swept mass (kg) below which every mass is stable.
    """

    stable_masses: bool
    stable_springs: bool
    max_stable_stiffness: float
    max_stable_mass: float

    @property
    def passive(self) -> bool:
        """Stable against all masses and all springs: against every passive environment."""
        return self.stable_masses and self.stable_springs


def worst_environment(
    impedance: TargetImpedance,
    inner: InnerLoop | None = None,
    springs: Sequence[float] | None = None,
    masses: Sequence[float] | None = None,
) -> WorstEnvironment:
    """The worst-environment root-locus test: sweep pure masses and pure springs.

    Args:
        impedance: The target impedance.
        inner: Inner-loop model; None for the ideal realisation.
        springs: Stiffnesses to sweep (N/m); 1e2..1e12 log-spaced by default.
        masses: Masses to sweep (kg); 1e-1..1e8 log-spaced by default.
    """
    ks = np.logspace(2, 12, 201) if springs is None else np.asarray(springs, float)
    ms = np.logspace(-1, 8, 181) if masses is None else np.asarray(masses, float)

    def sweep(values: np.ndarray, make: type[Environment], kw: str) -> tuple[bool, float]:
        last = 0.0
        for v in np.sort(values):
            if not is_stable(coupled_poles(impedance, make(**{kw: float(v)}), inner)):
                return False, last
            last = float(v)
        return True, last

    sk, kmax = sweep(ks, Environment, "stiffness")
    sm, mmax = sweep(ms, Environment, "mass")
    return WorstEnvironment(sm, sk, kmax, mmax)


def check_stable(
    impedance: TargetImpedance, environment: Environment, inner: InnerLoop | None = None, margin: float = 0.0
) -> np.ndarray:
    """Refuse an impedance that is unstable against the expected environment.

    Returns:
        The coupled poles (1/s).

    Raises:
        UnstableImpedance: A coupled pole has real part above ``-margin``.
    """
    poles = coupled_poles(impedance, environment, inner)
    if not is_stable(poles, margin):
        raise UnstableImpedance(
            (environment.mass, environment.damping, environment.stiffness),
            poles.tolist(),
            "lower the natural frequency or the inner-loop gain, or raise the damping",
        )
    return poles


def hydraulic_stiffness(boom: Boom, strokes: np.ndarray, hydraulics: Hydraulics) -> np.ndarray:
    """Each actuator's oil-column stiffness ``B (A1^2 / V1 + A2^2 / V2)`` (N/m; N m/rad for a motor
    shaft), with the chamber volumes at ``strokes`` (m; rad for motors)."""
    kh = np.empty(len(boom.actuators))
    for k, act in enumerate(boom.actuators):
        ch = hydraulics.actuators[k].chambers
        a1, a2 = float(boom.area_1[k]), float(boom.area_2[k])
        if isinstance(act, Cylinder):
            v1 = ch.dead_volume_a + a1 * (strokes[k] - act.lower)
            v2 = ch.dead_volume_b + a2 * (act.upper - strokes[k])
        else:
            v1, v2 = ch.dead_volume_a, ch.dead_volume_b
        kh[k] = hydraulics.bulk_modulus * (a1 * a1 / v1 + a2 * a2 / v2)
    return kh


def tool_compliance(boom: Boom, q: np.ndarray, hydraulics: Hydraulics | None = None) -> np.ndarray:
    """Compliance of the oil columns seen at the tool, (x, y, z, pitch) task space, at ``q``.

    Each actuator's hydraulic stiffness is ``B (A1^2 / V1 + A2^2 / V2)`` (N/m; N m/rad for a
    motor shaft) with the chamber volumes at the strokes of ``q``; the task-space compliance is
    ``J_x J_c^-1 diag(1 / k_h) J_c^-T J_x^T`` (m/N on the diagonal's first three entries).

    Raises:
        ModelError: The URDF lacks the hydraulic elements.
    """
    h = boom.hydraulics if hydraulics is None else hydraulics
    s = boom.state(q)
    kh = hydraulic_stiffness(boom, s.strokes, h)
    if s.J_c.shape[0] != s.J_c.shape[1]:  # several actuators on a joint: their springs in parallel
        return np.asarray(s.J_task @ np.linalg.solve(s.J_c.T @ (kh[:, None] * s.J_c), s.J_task.T))
    jci = np.linalg.inv(s.J_c)
    j = s.J_task @ jci
    return np.asarray(j @ np.diag(1.0 / kh) @ j.T)


@dataclass(frozen=True)
class BreakRelease:
    """What the oil columns do when a rock holding the tool's vertical force gives way.

    The columns hold the compression ``F C_zz`` (``C_zz`` from :func:`tool_compliance`); released,
    the tool falls along the columns' modes (joint-space ``M`` against ``J_c^T K_h J_c``),
    ``z(t) = -F sum_i (phi_zi / omega_i)^2 (1 - cos omega_i t)`` with the mass-normalised mode
    shapes' tool-Z components ``phi_zi``: undamped, its lowest point is at most ``2 F C_zz``
    (one mode: exactly that, half a period after the release). The lowest point is sought over
    one and a half periods of the mode with the largest share of ``C_zz`` (the first trough and
    the one after it).

    The same modes move the tool sideways too (``J_x phi_i`` has x and y components: the
    columns' coupling ``C_xz``, ``C_yz``): ``swing_m`` is the largest undamped distance of the tool
    from where the rock held it, all three axes, over one and a half periods of the slowest mode.

    Attributes:
        compliance_z: C_zz (m/N).
        drop_m: The undamped drop's lowest point (m).
        trough_s: Time of the first trough after the release (s): the time a catch has.
        omega: The modes' frequencies (rad/s), ascending.
        share: Each mode's share of ``C_zz`` (sums to 1).
        swing_m: The undamped tool's largest distance from the held point (m), x, y and z.
        swing_s: Its time after the release (s).
    """

    compliance_z: float
    drop_m: float
    trough_s: float
    omega: tuple[float, ...]
    share: tuple[float, ...]
    swing_m: float = math.nan
    swing_s: float = math.nan


def break_release(boom: Boom, q: np.ndarray, force: float, hydraulics: Hydraulics | None = None) -> BreakRelease:
    """The undamped release of the vertical tool force ``force`` (N, the rock pushing up) at ``q``.

    Raises:
        ModelError: The URDF lacks the hydraulic elements.
    """
    h = boom.hydraulics if hydraulics is None else hydraulics
    s = boom.state(q)
    kq = s.J_c.T @ np.diag(hydraulic_stiffness(boom, s.strokes, h)) @ s.J_c
    # M^-1/2 K M^-1/2 by a Cholesky factor of M: mass-normalised modes
    low = np.linalg.cholesky(s.mass_matrix)
    li = np.linalg.inv(low)
    w2, v = np.linalg.eigh(li @ kq @ li.T)
    phi = li.T @ v  # phi^T M phi = I, phi^T K phi = diag(w2)
    pz = s.J_task[2] @ phi
    modal = pz**2 / w2
    cz = float(np.sum(modal))
    w = np.sqrt(w2)
    t = np.linspace(0.0, 3.0 * math.pi / float(w[int(np.argmax(modal))]), 2000)
    shape = 1.0 - np.cos(np.outer(t, w))  # (T, modes)
    drop = force * shape @ modal
    rising = np.flatnonzero(np.diff(drop) < 0.0)  # the first sample after which the drop shrinks
    first = int(rising[0]) if rising.size else int(np.argmax(drop))
    t_swing = np.linspace(0.0, 3.0 * math.pi / float(w.min()), 4000)  # 1.5 periods of the slowest mode
    path = force * (1.0 - np.cos(np.outer(t_swing, w))) @ ((s.J_task[:3] @ phi) * (pz / w2)[None, :]).T  # (T, 3)
    dist = np.linalg.norm(path, axis=1)
    k = int(np.argmax(dist))
    return BreakRelease(
        cz, float(drop.max()), float(t[first]), tuple(float(x) for x in w), tuple(float(x) for x in modal / cz),
        float(dist[k]), float(t_swing[k]),
    )
