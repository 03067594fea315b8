"""Least-squares identification of the base parameters and friction, then a physically
consistent full parameter set.

1. Weighted least squares on the base regressor (Gautier's two steps: ordinary least squares,
   then rows weighted by the inverse residual standard deviation of their joint). This gives
   the base parameters, their standard deviations ``sigma_beta = sqrt(diag(s^2 (W^T W)^-1))``
   and the condition number of the weighted base regressor.
2. A physically consistent solution: the same weighted residual over the full parameters
   (QR-compressed), plus a small ridge term pulling the combinations the data cannot see
   towards the prior model (the URDF), subject to every body's pseudo-inertia being positive
   definite with a margin (positive mass, positive definite inertia, triangle inequalities and
   full density realisability; Wensing, Kim and Slotine 2017) and friction coefficients > 0.
   This convex problem (least squares over linear matrix inequalities) is solved by the
   log-det barrier interior-point method of :mod:`.barrier`, so the result is feasible by
   construction. (:mod:`.physical` has the equivalent LMI-free log-Cholesky map, used for
   checks.)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from breaker.errors import IdentificationError
from breaker.identification.barrier import solve_consistent
from breaker.identification.base_parameters import BaseParameters, base_parameters
from breaker.identification.physical import is_realisable
from breaker.identification.processing import IdentificationData
from breaker.identification.regressor import (
    ParameterLayout,
    friction_regressor,
    full_regressor,
    inertial_parameters,
    rigid_body_regressor,
    torque_difference_matrix,
)
from breaker.model import Boom


@dataclass(frozen=True)
class BodyInertia:
    """Identified inertial parameters of one body, in its joint's frame (= its URDF link frame).

    Attributes:
        joint: The joint that moves the body.
        mass: Mass (kg).
        com: Centre of mass (m), shape (3,).
        inertia: Rotational inertia about the centre of mass (kg m^2), shape (3, 3).
    """

    joint: str
    mass: float
    com: np.ndarray
    inertia: np.ndarray

    @classmethod
    def from_dynamic_parameters(cls, joint: str, phi: np.ndarray) -> BodyInertia:
        """From Pinocchio's 10 dynamic parameters."""
        inert = pin.Inertia.FromDynamicParameters(np.asarray(phi, float))
        return cls(joint, float(inert.mass), np.array(inert.lever), np.array(inert.inertia))


@dataclass(frozen=True)
class FrictionEstimate:
    """Identified Coulomb + viscous friction of one actuator (force on the actuator).

    Attributes:
        actuator: The actuator's name.
        coulomb_extend: Coulomb force while extending (N; N m of a motor shaft).
        viscous_extend: Viscous coefficient while extending (N s/m; N m s/rad).
        coulomb_retract: Coulomb force magnitude while retracting.
        viscous_retract: Viscous coefficient while retracting.
        std: Standard deviations of the four, from the least-squares step.
        offset: Identified constant force (N; N m), e.g. pressure sensor offsets; 0 if not
            identified. Not friction: :meth:`force` leaves it out.
    """

    actuator: str
    coulomb_extend: float
    viscous_extend: float
    coulomb_retract: float
    viscous_retract: float
    std: tuple[float, float, float, float]
    offset: float = 0.0

    @property
    def coulomb(self) -> float:
        """Mean Coulomb force of both directions."""
        return 0.5 * (self.coulomb_extend + self.coulomb_retract)

    @property
    def viscous(self) -> float:
        """Mean viscous coefficient of both directions."""
        return 0.5 * (self.viscous_extend + self.viscous_retract)

    def force(self, c_dot: np.ndarray) -> np.ndarray:
        """Friction force opposing ``c_dot`` (N; N m), with the sign of ``c_dot``."""
        c_dot = np.asarray(c_dot, float)
        out: np.ndarray = np.where(
            c_dot >= 0.0,
            self.coulomb_extend * np.sign(c_dot) + self.viscous_extend * c_dot,
            -self.coulomb_retract + self.viscous_retract * c_dot,
        )
        return out


@dataclass(frozen=True)
class IdentificationResult:
    """Everything the identification found.

    Attributes:
        base: The base parameter structure.
        beta: Weighted least-squares base parameters.
        beta_std: Their standard deviations.
        beta_consistent: Base parameters of the physically consistent solution.
        condition_number: Condition number of the weighted base regressor.
        phi: Physically consistent full parameters (inertial blocks then friction).
        bodies: The identified bodies, joint order.
        friction: The identified friction, actuator order.
        residual_rms: RMS torque residual per joint (N m) of the consistent solution.
        rows: Number of regression rows used.
        torque_difference: Whether the torque-difference form was used.
        skipped: Parts of the log left out, with the reason.
    """

    base: BaseParameters
    beta: np.ndarray
    beta_std: np.ndarray
    beta_consistent: np.ndarray
    condition_number: float
    phi: np.ndarray
    bodies: tuple[BodyInertia, ...]
    friction: tuple[FrictionEstimate, ...]
    residual_rms: np.ndarray
    rows: int
    torque_difference: bool
    skipped: tuple[str, ...]

    @property
    def relative_std(self) -> np.ndarray:
        """Standard deviation of each base parameter relative to its value (1 = 100 %)."""
        out: np.ndarray = self.beta_std / np.maximum(np.abs(self.beta), 1e-12)
        return out

    def gravity(self, boom: Boom, q: np.ndarray) -> np.ndarray:
        """Identified gravity torques at ``q`` (N m); ``boom`` gives the kinematics."""
        n = self.base.layout.n_inertial
        y = rigid_body_regressor(boom, q, np.zeros(boom.nq), np.zeros(boom.nq))[0]
        out: np.ndarray = y @ self.phi[:n]
        return out

    def torques(self, boom: Boom, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
        """Identified joint torques with friction (N m) for samples of shape (N, n).

        Force offsets are left out: they are taken for sensor offsets, not forces on the boom.
        """
        lay = self.base.layout
        w = full_regressor(boom, q, v, a, lay.directional, offsets=lay.offsets)
        phi = self.phi.copy()
        if lay.offsets:
            phi[lay.n_inertial :][~lay.positive] = 0.0
        out: np.ndarray = w @ phi
        return out

    def summary(self) -> str:
        """A human-readable report: condition number, base parameters with uncertainty, friction."""
        lines = [
            f"rows used {self.rows}, base parameters {self.base.rank}, condition number "
            f"{self.condition_number:.4g}" + (" (torque-difference form)" if self.torque_difference else ""),
            f"{'base parameter':<60}{'LS':>13}{'std':>11}{'rel %':>8}{'consistent':>13}",
        ]
        for name, b, s, c in zip(self.base.names, self.beta, self.beta_std, self.beta_consistent, strict=True):
            rel = 100.0 * s / max(abs(b), 1e-12)
            lines.append(f"{name[:59]:<60}{b:>13.5g}{s:>11.3g}{rel:>8.2f}{c:>13.5g}")
        lines.append("")
        lines.append(f"{'body':<12}{'mass kg':>10}  com m")
        for body in self.bodies:
            lines.append(f"{body.joint:<12}{body.mass:>10.2f}  {np.array2string(body.com, precision=4)}")
        lines.append("")
        lines.append(f"{'actuator':<18}{'Fc+':>10}{'Fc-':>10}{'Fv+':>12}{'Fv-':>12}{'offset':>10}")
        for f in self.friction:
            lines.append(
                f"{f.actuator:<18}{f.coulomb_extend:>10.4g}{f.coulomb_retract:>10.4g}"
                f"{f.viscous_extend:>12.4g}{f.viscous_retract:>12.4g}{f.offset:>10.4g}"
            )
        lines.append("residual RMS per joint (N m): " + np.array2string(self.residual_rms, precision=4))
        lines.extend(self.skipped)
        return "\n".join(lines)


def _scales(boom: Boom, phi_prior: np.ndarray) -> np.ndarray:
    """Per-parameter scale of the ridge term: m, m l, m l^2 per body."""
    out = np.empty_like(phi_prior)
    for b in range(len(phi_prior) // 10):
        p = phi_prior[10 * b : 10 * b + 10]
        m = max(abs(p[0]), 1e-3)
        ell = max(float(np.linalg.norm(p[1:4])) / m, 0.1)
        out[10 * b] = m
        out[10 * b + 1 : 10 * b + 4] = m * ell
        out[10 * b + 4 : 10 * b + 10] = m * ell * ell
    return out


def identify(
    boom: Boom,
    data: IdentificationData,
    *,
    directional: bool = False,
    offsets: bool = False,
    torque_difference: bool = False,
    regularization: float = 1.0,
    margin: float = 0.01,
    base: BaseParameters | None = None,
) -> IdentificationResult:
    """Identify inertial and friction parameters from processed data.

    Args:
        boom: The prior model: its kinematics define the regressor, its inertials are the prior
            that the ridge term pulls unidentifiable combinations towards.
        data: Output of :func:`breaker.identification.prepare` (or synthetic).
        directional: Separate friction for extension and retraction.
        offsets: Identify a constant force per actuator too (pressure sensor offsets); not
            with ``directional``, which then turns it off.
        torque_difference: Regress on ``tau_i - tau_{i+1}`` (thesis section 2.2).
        regularization: Weight of the ridge term relative to one whitened residual row.
        margin: Each body's pseudo-inertia is at least ``margin`` times the prior's, so the
            result is strictly inside the realisable set (strict triangle inequalities).
        base: Precomputed base parameters (from :func:`base_parameters`).

    Raises:
        IdentificationError: Too few rows, or the excitation does not determine the base
            parameters (rank-deficient regressor).
    """
    offsets = offsets and not directional
    base = base or base_parameters(boom, directional, offsets)
    lay = base.layout
    if base.layout.directional != directional or base.layout.offsets != offsets:
        raise IdentificationError("option 'base'", "was computed with a different friction layout")
    n = boom.nq
    y = np.concatenate(
        [rigid_body_regressor(boom, data.q, data.v, data.a), friction_regressor(data.jc, data.c_dot, directional, offsets)],
        axis=2,
    )  # (N, n, P)
    tau = np.asarray(data.tau, float)
    mask = np.asarray(data.row_mask, bool)
    if torque_difference:
        d = torque_difference_matrix(boom)
        y = np.einsum("ij,tjp->tip", d, y)
        tau = tau @ d.T
        mask = ~(((~mask).astype(float)) @ np.abs(d.T) > 0)
    joint_of_row = np.broadcast_to(np.arange(n), mask.shape)[mask]
    w_full = y[mask]  # (R, P)
    t_vec = tau[mask]
    rows = w_full.shape[0]
    if rows < 3 * base.rank:
        raise IdentificationError(
            "data", f"{rows} usable rows for {base.rank} base parameters; record a longer excitation"
        )
    w_b = base.reduce(w_full)
    # step 1: OLS, per-joint residual spread, then WLS
    beta_ols = np.linalg.lstsq(w_b, t_vec, rcond=None)[0]
    res = t_vec - w_b @ beta_ols
    sigma = np.ones(n)
    for j in range(n):
        sel = joint_of_row == j
        if np.count_nonzero(sel) > 1:
            sigma[j] = max(float(np.sqrt(np.mean(res[sel] ** 2))), 1e-9)
    wt = 1.0 / sigma[joint_of_row]
    a_w = w_b * wt[:, None]
    b_w = t_vec * wt
    sv = np.linalg.svd(a_w, compute_uv=False)
    if sv[-1] <= 1e-12 * sv[0]:
        raise IdentificationError(
            "data", "the excitation does not determine all base parameters (rank-deficient regressor)"
        )
    cond = float(sv[0] / sv[-1])
    beta, *_ = np.linalg.lstsq(a_w, b_w, rcond=None)
    r_w = b_w - a_w @ beta
    s2 = float(r_w @ r_w) / max(rows - base.rank, 1)
    cov = s2 * np.linalg.inv(a_w.T @ a_w)
    beta_std = np.sqrt(np.diag(cov))
    # step 2: physically consistent full parameters
    full_w = w_full * wt[:, None]
    q_mat, r_mat = np.linalg.qr(full_w, mode="reduced")
    rhs = q_mat.T @ b_w
    phi_prior = inertial_parameters(boom)
    scale = _scales(boom, phi_prior)
    nb = lay.n_inertial // 10
    # pseudo-inertia J >= margin J_prior: realisable with a margin, not on the boundary
    floor = margin * phi_prior
    fric_ls = base_friction_guess(base, beta)
    positive = lay.positive
    fric0 = np.where(positive, np.maximum(np.abs(fric_ls), 1e-6 * (np.abs(fric_ls).max() + 1.0)), fric_ls)
    x0 = np.concatenate([phi_prior, fric0])
    sq = math.sqrt(regularization)
    a_obj = np.vstack([r_mat, np.hstack([sq * np.diag(1.0 / scale), np.zeros((lay.n_inertial, lay.n_friction))])])
    b_obj = np.concatenate([rhs, sq * phi_prior / scale])
    x_scale = np.concatenate([scale, np.maximum(np.abs(fric0), 1e-3 * (np.abs(fric0).max() + 1.0))])
    sol = solve_consistent(a_obj, b_obj, lay.n_inertial, x0, floor, x_scale, positive=positive)
    phi_rb, fr = sol[: lay.n_inertial], sol[lay.n_inertial :]
    phi = np.concatenate([phi_rb, fr])
    for b in range(nb):
        if not is_realisable(phi_rb[10 * b : 10 * b + 10], tol=-1e-9):
            raise IdentificationError(f"body '{lay.bodies[b]}'", "consistent solution is not realisable")
    bodies = tuple(
        BodyInertia.from_dynamic_parameters(lay.bodies[b], phi_rb[10 * b : 10 * b + 10]) for b in range(nb)
    )
    std_full = _friction_std(base, beta_std)
    friction = tuple(_friction(lay, k, fr, std_full) for k in range(len(lay.actuators)))
    res_c = t_vec - w_full @ phi
    rms = np.array(
        [float(np.sqrt(np.mean(res_c[joint_of_row == j] ** 2))) if np.any(joint_of_row == j) else 0.0 for j in range(n)]
    )
    return IdentificationResult(
        base, beta, beta_std, base.base(phi), cond, phi, bodies, friction, rms, rows, torque_difference, data.skipped
    )


def base_friction_guess(base: BaseParameters, beta: np.ndarray) -> np.ndarray:
    """Friction parameters read off the base vector (friction columns are base columns)."""
    lay = base.layout
    out = np.zeros(lay.n_friction)
    for i, col in enumerate(base.independent):
        if col >= lay.n_inertial:
            out[col - lay.n_inertial] = beta[i]
    return out


def _friction_std(base: BaseParameters, beta_std: np.ndarray) -> np.ndarray:
    return base_friction_guess(base, beta_std)


def _friction(lay: ParameterLayout, k: int, fr: np.ndarray, std: np.ndarray) -> FrictionEstimate:
    p = lay.per_actuator
    block, sd = fr[p * k : p * k + p], std[p * k : p * k + p]
    offset = float(block[-1]) if lay.offsets else 0.0
    if lay.directional:
        c_p, v_p, c_n, v_n = block[:4]
        return FrictionEstimate(lay.actuators[k], float(c_p), float(v_p), float(c_n), float(v_n), (sd[0], sd[1], sd[2], sd[3]), offset)
    c, v = block[:2]
    return FrictionEstimate(lay.actuators[k], float(c), float(v), float(c), float(v), (sd[0], sd[1], sd[0], sd[1]), offset)
