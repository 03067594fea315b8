"""Excitation trajectories: band-limited Fourier series per joint, optimised for the regressor.

``q_j(t) = q0_j + sum_l a_jl / (w l) sin(w l t) - b_jl / (w l) cos(w l t)``, ``w = 2 pi / T``
(Swevers et al. 1997): periodic, so it can be repeated and averaged, and band-limited to
``harmonics / T`` Hz. The coefficients minimise the condition number of the stacked base
regressor (rigid body and friction) over one period, subject to, at every check point: joint
limits (with a margin), stroke limits, joint velocity limits (a fraction of the URDF's),
optional acceleration limits, and the tool tip above the grid (``z >= clearance``). Velocity
and acceleration are zero at ``t = 0``, so the run starts from rest at ``q(0)``. SLSQP solves
it; the start is a random feasible scaled series around a centre posture.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.optimize

from breaker.errors import IdentificationError
from breaker.identification.base_parameters import BaseParameters, base_parameters
from breaker.identification.regressor import full_regressor
from breaker.model import Boom


@dataclass(frozen=True)
class FourierTrajectory:
    """A periodic joint trajectory.

    Attributes:
        period: Period T (s).
        q0: Offsets (rad), shape (n,).
        a: Sine coefficients of the velocity (rad/s), shape (n, L).
        b: Cosine coefficients of the velocity (rad/s), shape (n, L).
    """

    period: float
    q0: np.ndarray
    a: np.ndarray
    b: np.ndarray

    @property
    def omega(self) -> float:
        """Base angular frequency (rad/s)."""
        return 2.0 * np.pi / self.period

    def _terms(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        t = np.atleast_1d(np.asarray(t, float))
        wl = self.omega * np.arange(1, self.a.shape[1] + 1)  # (L,)
        ph = t[:, None] * wl[None, :]  # (N, L)
        return np.sin(ph), np.cos(ph), wl

    def position(self, t: np.ndarray) -> np.ndarray:
        """Joint positions (rad), shape (N, n)."""
        s, c, wl = self._terms(t)
        out: np.ndarray = self.q0 + s @ (self.a / wl).T - c @ (self.b / wl).T
        return out

    def velocity(self, t: np.ndarray) -> np.ndarray:
        """Joint velocities (rad/s), shape (N, n)."""
        s, c, _ = self._terms(t)
        out: np.ndarray = c @ self.a.T + s @ self.b.T
        return out

    def acceleration(self, t: np.ndarray) -> np.ndarray:
        """Joint accelerations (rad/s^2), shape (N, n)."""
        s, c, wl = self._terms(t)
        out: np.ndarray = -s @ (self.a * wl).T + c @ (self.b * wl).T
        return out


@dataclass(frozen=True)
class ExcitationLimits:
    """Where the excitation may go.

    Attributes:
        joint_margin: Distance kept from each joint limit (rad).
        stroke_margin: Distance kept from each stroke limit (m; rad of a motor shaft).
        velocity_fraction: Fraction of the URDF velocity limits allowed.
        max_acceleration: Joint acceleration limit (rad/s^2), one value or per joint; None for
            none.
        clearance: Lowest tool tip height above the grid top (m).
    """

    joint_margin: float = 0.05
    stroke_margin: float = 0.01
    velocity_fraction: float = 0.8
    max_acceleration: float | tuple[float, ...] | None = None
    clearance: float = 0.5

    def __post_init__(self) -> None:
        if not 0.0 < self.velocity_fraction <= 1.0:
            raise IdentificationError("option 'velocity_fraction'", f"must lie in (0, 1], got {self.velocity_fraction!r}")
        if self.joint_margin < 0.0 or self.stroke_margin < 0.0:
            raise IdentificationError("option 'joint_margin'/'stroke_margin'", "margins must be >= 0")


@dataclass(frozen=True)
class ExcitationDesign:
    """An optimised excitation and how good it is.

    Attributes:
        trajectory: The trajectory.
        condition_number: Condition number of the base regressor over one period.
        initial_condition_number: The same for the starting guess.
        violation: Largest constraint violation at the check points (0 when feasible).
    """

    trajectory: FourierTrajectory
    condition_number: float
    initial_condition_number: float
    violation: float


def constraint_values(
    boom: Boom, traj: FourierTrajectory, limits: ExcitationLimits, times: np.ndarray
) -> np.ndarray:
    """All inequality constraints at ``times``, each >= 0 when satisfied (rad, m, rad/s)."""
    q = traj.position(times)
    v = traj.velocity(times)
    out = [
        (q - (boom.q_lower + limits.joint_margin)).ravel(),
        ((boom.q_upper - limits.joint_margin) - q).ravel(),
        (limits.velocity_fraction * boom.v_max - np.abs(v)).ravel(),
    ]
    strokes = np.array([boom.strokes(qk) for qk in q])
    out.append((strokes - (boom.c_lower + limits.stroke_margin)).ravel())
    out.append(((boom.c_upper - limits.stroke_margin) - strokes).ravel())
    z = np.array([boom.tool_position(qk)[2] for qk in q])
    out.append(z - limits.clearance)
    if limits.max_acceleration is not None:
        amax = np.broadcast_to(np.asarray(limits.max_acceleration, float), (boom.nq,))
        out.append((amax - np.abs(traj.acceleration(times))).ravel())
    return np.concatenate(out)


def regressor_condition(
    boom: Boom, base: BaseParameters, traj: FourierTrajectory, times: np.ndarray
) -> float:
    """Condition number of the base regressor stacked over ``times``."""
    w = full_regressor(
        boom,
        traj.position(times),
        traj.velocity(times),
        traj.acceleration(times),
        base.layout.directional,
        offsets=base.layout.offsets,
    )
    wb = base.reduce(w.reshape(-1, base.layout.size))
    sv = np.linalg.svd(wb, compute_uv=False)
    return float(sv[0] / max(sv[-1], 1e-300))


def _center(boom: Boom, limits: ExcitationLimits, rng: np.random.Generator) -> np.ndarray:
    """A posture far from the joint limits with the tool well above the grid.

    The joint box's middle when the tool clears the grid there; otherwise the sampled posture
    farthest from its nearest limit (relative to the span), then each joint moved in turn as far
    towards its middle as the clearance allows. A joint the clearance does not constrain (a
    hammer side-tilt) thus sits at its middle, where the excitation can swing it both
    ways: a centre left wherever the random draw put it (a side-tilt at +0.09 of +-0.30 rad) costs
    that joint half its amplitude and the gravity parameters it would show.
    """
    span = boom.q_upper - boom.q_lower
    mid: np.ndarray = 0.5 * (boom.q_lower + boom.q_upper)

    def clear(q: np.ndarray) -> bool:
        return bool(boom.tool_position(q)[2] >= limits.clearance + 0.5)

    if clear(mid):
        return mid
    best, best_score = boom.neutral(), -np.inf
    for q in np.vstack([boom.neutral(), rng.uniform(boom.q_lower + 0.2 * span, boom.q_upper - 0.2 * span, (300, boom.nq))]):
        if not clear(q):
            continue
        score = float(np.min(np.minimum(q - boom.q_lower, boom.q_upper - q) / span))
        if score > best_score:
            best, best_score = q, score
    if best_score == -np.inf:
        raise IdentificationError(
            "excitation", f"no posture with the tool at least {limits.clearance + 0.5:.2f} m above the grid"
        )
    best = np.array(best, float)
    # a joint gravity never loads (a vertical slew) is left where drawn: the dynamics do not
    # depend on its angle, so its centre shows no parameter
    probe = np.random.default_rng(0).uniform(boom.q_lower, boom.q_upper, (8, boom.nq))
    g_peak = np.max(np.abs([boom.gravity(q) for q in probe]), axis=0)
    loaded = g_peak > 1e-9 * max(float(g_peak.max()), 1.0)
    for _ in range(8):  # towards the middle, joint by joint (margins only grow), until it stays
        before = best.copy()
        for j in np.flatnonzero(loaded):
            lo, hi = 0.0, 1.0
            trial = best.copy()
            trial[j] = mid[j]
            if clear(trial):
                best = trial
                continue
            for _ in range(16):
                f = 0.5 * (lo + hi)
                trial[j] = best[j] + f * (mid[j] - best[j])
                lo, hi = (f, hi) if clear(trial) else (lo, f)
            best[j] = best[j] + lo * (mid[j] - best[j])
        if np.max(np.abs(best - before) / span) < 1e-4:
            break
    return best


def design_excitation(
    boom: Boom,
    period: float = 20.0,
    harmonics: int = 5,
    limits: ExcitationLimits | None = None,
    base: BaseParameters | None = None,
    points: int = 80,
    center: np.ndarray | None = None,
    seed: int = 0,
    maxiter: int = 60,
) -> ExcitationDesign:
    """Optimise a Fourier excitation for ``boom``.

    Args:
        boom: The boom.
        period: Period T (s).
        harmonics: Number of harmonics L (bandwidth L / T Hz).
        limits: Where the trajectory may go.
        base: Base parameters (computed if None).
        points: Check points per period for the cost and the constraints.
        center: Centre posture q0 (rad); a posture far from the limits if None.
        seed: Random seed of the starting guess.
        maxiter: SLSQP iterations.

    Raises:
        IdentificationError: No feasible trajectory was found.
    """
    limits = limits or ExcitationLimits()
    base = base or base_parameters(boom, seed=seed)
    rng = np.random.default_rng(seed)
    n, L = boom.nq, harmonics
    q_c = _center(boom, limits, rng) if center is None else np.asarray(center, float)
    times = np.linspace(0.0, period, points, endpoint=False)
    w = 2.0 * np.pi / period
    lvec = np.arange(1, L + 1)

    def unpack(x: np.ndarray) -> FourierTrajectory:
        a = x[: n * L].reshape(n, L)
        b = x[n * L : 2 * n * L].reshape(n, L)
        return FourierTrajectory(period, x[2 * n * L :], a, b)

    # starting guess: random coefficients with sum a = 0, sum l b = 0, scaled to be feasible
    a0 = rng.normal(size=(n, L)) / lvec
    a0 -= a0.mean(axis=1, keepdims=True)
    b0 = rng.normal(size=(n, L)) / lvec
    b0 -= np.outer((b0 @ lvec) / (lvec @ lvec), lvec)
    q0 = q_c + (b0 / (w * lvec)).sum(axis=1)  # so that q(0) is near the centre
    x0 = np.concatenate([a0.ravel(), b0.ravel(), q0])
    coeffs = x0[: 2 * n * L].copy()

    def scaled(sc: np.ndarray) -> np.ndarray:
        c = coeffs * np.repeat(np.tile(sc[:, None], (1, L)).ravel()[None, :], 2, axis=0).ravel()
        return np.concatenate([c, q_c + (c[n * L :].reshape(n, L) / (w * lvec)).sum(axis=1)])

    # grow each joint's amplitude in turn to the largest feasible one (bisection): a start that
    # already uses the velocity limits and the workspace
    sc = np.zeros(n)
    if np.min(constraint_values(boom, unpack(scaled(sc)), limits, times)) < 0.0:
        raise IdentificationError("excitation", "the centre posture itself violates the limits")
    for j in range(n):
        lo, hi = 0.0, 1.0
        trial = sc.copy()
        trial[j] = hi
        while np.min(constraint_values(boom, unpack(scaled(trial)), limits, times)) >= 0.0 and hi < 1e3:
            lo, hi = hi, 2.0 * hi
            trial[j] = hi
        for _ in range(12):
            mid = 0.5 * (lo + hi)
            trial[j] = mid
            if np.min(constraint_values(boom, unpack(scaled(trial)), limits, times)) >= 0.0:
                lo = mid
            else:
                hi = mid
        sc[j] = 0.95 * lo
    x0 = scaled(sc)
    if np.min(constraint_values(boom, unpack(x0), limits, times)) < 0.0:
        raise IdentificationError("excitation", "no feasible starting trajectory around the centre posture")
    cond0 = regressor_condition(boom, base, unpack(x0), times)
    eq = np.zeros((2 * n, x0.size))
    for j in range(n):
        eq[j, j * L : (j + 1) * L] = 1.0  # v(0) = sum_l a_jl = 0
        eq[n + j, n * L + j * L : n * L + (j + 1) * L] = lvec * w  # a(0) = sum_l b_jl w l = 0

    def cost(x: np.ndarray) -> float:
        return float(np.log(regressor_condition(boom, base, unpack(x), times)))

    res = scipy.optimize.minimize(
        cost,
        x0,
        method="SLSQP",
        constraints=[
            {"type": "eq", "fun": lambda x: eq @ x, "jac": lambda x: eq},
            {"type": "ineq", "fun": lambda x: constraint_values(boom, unpack(x), limits, times)},
        ],
        options={"maxiter": maxiter, "ftol": 1e-6},
    )
    dense = np.linspace(0.0, period, 25 * points, endpoint=False)

    def made_feasible(traj: FourierTrajectory) -> FourierTrajectory | None:
        """Shrink the oscillation about its mean until the dense check holds."""
        for _ in range(150):
            if np.min(constraint_values(boom, traj, limits, dense)) >= 0.0:
                return traj
            traj = FourierTrajectory(period, traj.q0, 0.97 * traj.a, 0.97 * traj.b)
        return None

    candidates = [made_feasible(unpack(x0))]
    if np.all(np.isfinite(res.x)):
        candidates.append(made_feasible(unpack(res.x)))
    feasible = [c for c in candidates if c is not None]
    if not feasible:
        raise IdentificationError("excitation", "no trajectory inside the limits was found")
    conds = [regressor_condition(boom, base, c, times) for c in feasible]
    best = int(np.argmin(conds))
    traj = feasible[best]
    viol = float(max(0.0, -np.min(constraint_values(boom, traj, limits, dense))))
    return ExcitationDesign(traj, conds[best], cond0, viol)
