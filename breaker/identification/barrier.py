"""A log-det barrier interior-point solver for the physically consistent least squares.

``min ||A phi - b||^2`` subject to ``J_i(phi) - margin J_i(prior) > 0`` for each body's 4 x 4
pseudo-inertia (linear in phi, Wensing et al. 2017) and ``f > 0`` for friction coefficients (other trailing variables, e.g. force offsets, free).
The problem is convex (a quadratic over linear matrix inequalities); the barrier
``t ||A phi - b||^2 - sum log det(J_i - margin J0_i) - sum log f_k`` is minimised by damped
Newton steps for increasing ``t`` (Boyd and Vandenberghe, ch. 11) until the duality gap bound
``(4 bodies + friction) / t`` is below ``tol`` of the objective.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from breaker.errors import IdentificationError

_BASIS = np.stack(
    [np.asarray(pin.PseudoInertia.FromDynamicParameters(e).toMatrix()) for e in np.eye(10)]
)  # (10, 4, 4): J(phi) = sum_p phi_p E_p


def pseudo_inertias(phi_rb: np.ndarray) -> np.ndarray:
    """Pseudo-inertias of stacked 10-parameter blocks, shape (nb, 4, 4)."""
    blocks = np.asarray(phi_rb, float).reshape(-1, 10)
    out: np.ndarray = np.einsum("bp,pij->bij", blocks, _BASIS)
    return out


def solve_consistent(
    a: np.ndarray,
    b: np.ndarray,
    n_inertial: int,
    x0: np.ndarray,
    floor: np.ndarray,
    scale: np.ndarray,
    tol: float = 1e-10,
    max_newton: int = 2000,
    positive: np.ndarray | None = None,
) -> np.ndarray:
    """Minimise ``||a x - b||^2`` with realisable bodies and positive friction.

    Args:
        a: Objective matrix, shape (r, P).
        b: Right-hand side, shape (r,).
        n_inertial: Number of rigid-body parameters (10 per body, first in x).
        x0: Strictly feasible start, shape (P,).
        floor: Rigid-body parameters whose pseudo-inertias bound each body's from below.
        scale: Typical magnitude of each variable (for a well-scaled Newton system).
        tol: Relative duality-gap tolerance.
        max_newton: Newton steps in all.
        positive: Which variables after the rigid-body ones must be positive (all if None).

    Returns:
        The solution, shape (P,).
    """
    nb = n_inertial // 10
    pos = np.ones(x0.size - n_inertial, bool) if positive is None else np.asarray(positive, bool)
    ip = n_inertial + np.flatnonzero(pos)  # indices of the positive variables
    nf = int(ip.size)
    j_floor = pseudo_inertias(floor)
    a_s = a * scale  # in scaled variables y = x / scale
    h0 = 2.0 * a_s.T @ a_s
    y = x0 / scale

    def feasible(y: np.ndarray) -> tuple[bool, np.ndarray]:
        x = y * scale
        js = pseudo_inertias(x[:n_inertial]) - j_floor
        try:
            np.linalg.cholesky(js)
        except np.linalg.LinAlgError:
            return False, js
        return bool(np.all(x[ip] > 0.0)), js

    def value(y: np.ndarray, t: float, js: np.ndarray) -> float:
        r = a_s @ y - b
        logdet = float(np.sum(np.linalg.slogdet(js)[1]))
        return t * float(r @ r) - logdet - float(np.sum(np.log(y[ip] * scale[ip])))

    ok, js = feasible(y)
    if not ok:
        raise IdentificationError("barrier start", "not strictly feasible (every pseudo-inertia must be positive definite)")
    r0 = a_s @ y - b
    t = (4 * nb + nf) / max(float(r0 @ r0), 1e-12)
    m = 4 * nb + nf
    steps = 0
    while steps < max_newton:
        for _ in range(60):
            steps += 1
            r = a_s @ y - b
            grad = 2.0 * t * a_s.T @ r
            hess = t * h0
            jinv = np.linalg.inv(js)
            # d/dy_p of -log det: -tr(Jinv E_p) scale_p; Hessian tr(Jinv E_p Jinv E_q)
            for i in range(nb):
                sl = slice(10 * i, 10 * i + 10)
                mp = np.einsum("ij,pjk->pik", jinv[i], _BASIS) * scale[sl, None, None]
                grad[sl] -= np.einsum("pii->p", mp)
                hess[sl, sl] += np.einsum("pij,qji->pq", mp, mp)
            yf = y[ip]
            grad[ip] -= 1.0 / yf
            hess[ip, ip] += 1.0 / yf**2
            try:
                step = -np.linalg.solve(hess, grad)
            except np.linalg.LinAlgError:
                step = -np.linalg.lstsq(hess, grad, rcond=None)[0]
            decrement = float(-grad @ step)
            if decrement < 1e-10:
                break
            f_now = value(y, t, js)
            s = 1.0
            while s > 1e-12:
                y_new = y + s * step
                ok, js_new = feasible(y_new)
                if ok and value(y_new, t, js_new) <= f_now - 0.25 * s * decrement:
                    break
                s *= 0.5
            else:
                break
            y, js = y_new, js_new
            if steps >= max_newton:
                break
        r = a_s @ y - b
        if m / t < tol * max(float(r @ r), 1e-12):
            break
        t *= 20.0
    out: np.ndarray = y * scale
    return out
