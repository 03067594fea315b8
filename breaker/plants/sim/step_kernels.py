"""The integrators' physics steps around the circuit kernels, compiled with numba.

Each kernel does, in the same order and with the same arithmetic, what the step of
:mod:`~breaker.plants.sim.integrator` documents; Pinocchio's calls (ABA, CRBA, the contact
Jacobian) stay between them. The fast step (diagonal ``J_c``) is :func:`fast_forces`, ABA,
:func:`fast_settle`. The general step is :func:`general_pre`, ABA and CRBA (and the tool
contact, in Python, when active), :func:`general_post`; its stroke map is the law of cosines,
the gears and the four-bars inline (:func:`~breaker.model.boom_state.strokes_kernel`, shared
with ``Boom.state``) or, for cylinders between any two frames, the model's own
(:meth:`~breaker.model.Boom.strokes_and_jacobian`) between the kernels.

Within a control period the Python between two steps' kernels is only bookkeeping, so each
step's last kernel also runs the next step's first (:func:`fast_settle_forces`,
:func:`general_post_pre`); where the tool is high above every surface (:func:`tool_high`, on
live views of ABA's placement of the tool's joint) the whole rest of a step is one call
(:func:`fast_free_step`, :func:`general_free_step`); the end of a period (finiteness, stroke
rates, piston forces for the oil's heat balance) is :func:`period_end`. Each does the same
arithmetic in the same order as the separate calls: the trajectories are bitwise the same.

The state buffer ``Z`` (:class:`~breaker.plants.sim.integrator.State`) holds ``q, v`` (n each),
``p`` (2m), ``x, xd, u`` (m each); the general step's work buffer ``G`` is laid out by
:func:`general_layout`.

numba's disk cache (``cache=True``) keys each kernel on its own file only: these kernels inline
:func:`~breaker.plants.sim.circuit_kernels.forces` and ``settle``, so after editing
``circuit_kernels.py`` delete ``__pycache__/step_kernels.*.nb[ic]`` (or the old circuit runs on).
"""

from __future__ import annotations

import math

import numba
import numpy as np

from breaker.model.boom_state import strokes_kernel
from breaker.plants.sim.circuit_kernels import K_H, K_N, K_TH, W_DD, W_G, forces, settle


def general_layout(n: int, m: int) -> dict[str, tuple[int, int]]:
    """The parts of the general step's buffer ``G``: name -> (start, length)."""
    parts = {"qm": n, "c": m, "cm": m, "jc": m * n, "cd": m, "tau": n, "cn": m, "fenv": n, "jn": n, "dz": 1,
             "dv": n, "dc": m, "e": m, "db": m, "w": n * n, "rhs": n}  # fmt: skip
    out, o = {}, 0
    for name, size in parts.items():
        out[name] = (o, size)
        o += size
    return out


@numba.njit(cache=True)
def fast_forces(
    K: np.ndarray, R: np.ndarray, W: np.ndarray, Z: np.ndarray, qm: np.ndarray, tau: np.ndarray, arm: np.ndarray
) -> None:  # pragma: no cover - compiled
    """The fast step before ABA: ``qm = q + h/2 v`` and the forces there (into ``tau``, ``arm``)."""
    n = tau.shape[0]
    m = R.shape[0]
    hh = 0.5 * K[K_H]
    for i in range(n):
        qm[i] = Z[i] + hh * Z[n + i]
    o = 2 * n
    v = Z[n:o]
    forces(K, R, W, Z[o + 2 * m : o + 3 * m], Z[o : o + 2 * m], qm, v, v, tau, arm, True)


@numba.njit(cache=True)
def fast_settle(K: np.ndarray, R: np.ndarray, W: np.ndarray, Z: np.ndarray, acc: np.ndarray, scratch: np.ndarray) -> None:  # pragma: no cover - compiled
    """The fast step after ABA: ``dv = h acc``, ``q += h (v + dv / 2)``, ``v += dv``, then ``settle``.

    ``scratch`` holds 2 n floats (the velocity change and the velocities at the step's start).
    """
    n = acc.shape[0]
    m = R.shape[0]
    h = K[K_H]
    th = K[K_TH]
    dv = scratch[:n]
    v0 = scratch[n : 2 * n]
    for i in range(n):
        dvi = h * acc[i]
        vi = Z[n + i]
        dv[i] = dvi
        v0[i] = vi
        Z[i] += h * (vi + th * dvi)
        Z[n + i] = vi + dvi
    o = 2 * n
    settle(K, R, W, Z[o : o + 2 * m], Z[o + 2 * m : o + 3 * m], Z[o + 3 * m : o + 4 * m], Z[o + 4 * m : o + 5 * m], dv, Z[:n], v0, True)


@numba.njit(cache=True)
def general_pre(
    K: np.ndarray, R: np.ndarray, W: np.ndarray, Z: np.ndarray, G: np.ndarray, SM: np.ndarray, inline: bool
) -> bool:  # pragma: no cover - compiled
    """The general step before ABA: with ``inline`` the half step ``qm`` and the strokes ``c`` (at
    q), ``cm``, ``J_c`` (at qm) first (otherwise the caller has put them in ``G``); then the
    stroke rates ``J_c v``, the circuit's forces and the joint torques ``J_c^T g``. False (and
    nothing done) where a linkage cannot close."""
    m = R.shape[0]
    n = int(K[K_N])
    o = 2 * n
    h = K[K_H]
    qm = G[0:n]
    c = G[n : n + m]
    cm = G[n + m : n + 2 * m]
    jc = G[n + 2 * m : n + 2 * m + m * n].reshape((m, n))
    o_cd = n + 2 * m + m * n
    cd = G[o_cd : o_cd + m]
    tau = G[o_cd + m : o_cd + m + n]
    q = Z[:n]
    v = Z[n:o]
    if inline:
        hh = 0.5 * h
        for i in range(n):
            qm[i] = q[i] + hh * v[i]
        jc[:, :] = 0.0
        if not (strokes_kernel(SM, q, c, jc, False) and strokes_kernel(SM, qm, cm, jc, True)):
            return False
    for k in range(m):
        s = 0.0
        for i in range(n):
            s += jc[k, i] * v[i]
        cd[k] = s
    forces(K, R, W, Z[o + 2 * m : o + 3 * m], Z[o : o + 2 * m], cm, cd, c, tau, tau, False)
    g = W[W_G]
    for i in range(n):
        s = 0.0
        for k in range(m):
            s += jc[k, i] * g[k]
        tau[i] = s
    return True


@numba.njit(cache=True)
def general_post(
    K: np.ndarray, R: np.ndarray, W: np.ndarray, Z: np.ndarray, G: np.ndarray, SM: np.ndarray,
    a: np.ndarray, mass: np.ndarray, contact: int, inline: bool,
) -> None:  # pragma: no cover - compiled
    """The general step after ABA and CRBA: ``(M + h/2 W) dv = h (tau - C v - G + J^T f)`` as
    ``dv = h a + (M + h/2 W)^-1 h (-h/2 W a + J^T f - ...)`` with ``W = J_c^T D J_c`` (plus the
    contact's rank-one term), then ``q``, ``v`` and, with ``inline``, the strokes at the new ``q``
    and the circuit's settle (otherwise :func:`general_settle` after the caller's stroke map).

    Args:
        a: ABA's acceleration at ``qm`` (rad/s^2).
        mass: CRBA's mass matrix there, full (kg m^2).
        contact: 0 no tool contact; 1 the joint torques ``G["fenv"]`` of the tool force;
            2 also the implicit contact term ``G["dz"]`` along ``G["jn"]``.
    """
    m = R.shape[0]
    n = int(K[K_N])
    h = K[K_H]
    th = K[K_TH]
    thh = th * h
    o = n + 2 * m
    c = G[n : n + m]
    jc = G[o : o + m * n].reshape((m, n))
    o += m * n + m + n  # past jc, cd, tau
    cn = G[o : o + m]
    fenv = G[o + m : o + m + n]
    jn = G[o + m + n : o + m + 2 * n]
    dz = G[o + m + 2 * n]
    o += m + 2 * n + 1
    dv = G[o : o + n]
    dc = G[o + n : o + n + m]
    cp = G[o + n + m : o + n + 2 * m]
    o += n + 3 * m
    w = G[o : o + n * n].reshape((n, n))
    rhs = G[o + n * n : o + n * n + n]
    dd = W[W_DD]
    for r in range(n):
        for s in range(n):
            acc = 0.0
            for k in range(m):
                acc += jc[k, r] * dd[k] * jc[k, s]
            w[r, s] = acc
    nth = -th * h
    for r in range(n):
        acc = 0.0
        for s in range(n):
            acc += w[r, s] * a[s]
        rhs[r] = nth * acc
    if contact > 0:
        for r in range(n):
            rhs[r] = rhs[r] + fenv[r]
    if contact > 1:
        ja = 0.0
        for r in range(n):
            ja += jn[r] * a[r]
        f = thh * dz * ja
        for r in range(n):
            rhs[r] = rhs[r] - f * jn[r]
        for r in range(n):
            for s in range(n):
                w[r, s] = w[r, s] + dz * (jn[r] * jn[s])
    A = np.empty((n, n))
    b = np.empty(n)
    for r in range(n):
        b[r] = h * rhs[r]
        for s in range(n):
            A[r, s] = mass[r, s] + thh * w[r, s]
    y = np.linalg.solve(A, b)
    q = Z[:n]
    v = Z[n : 2 * n]
    t = np.empty(n)
    for i in range(n):
        dv[i] = h * a[i] + y[i]
        t[i] = v[i] + th * dv[i]
    for k in range(m):
        acc = 0.0
        acc2 = 0.0
        for i in range(n):
            acc += jc[k, i] * t[i]
            acc2 += jc[k, i] * dv[i]
        cp[k] = c[k] + h * acc
        dc[k] = acc2
    for i in range(n):
        q[i] += h * t[i]
        v[i] += dv[i]
    if inline:
        strokes_kernel(SM, q, cn, jc, False)  # (NaN where a linkage cannot close: a divergence)
        general_settle(K, R, W, Z, G)


@numba.njit(cache=True)
def general_settle(K: np.ndarray, R: np.ndarray, W: np.ndarray, Z: np.ndarray, G: np.ndarray) -> None:  # pragma: no cover - compiled
    """The circuit's settle after a general step: the stroke-rate change ``J_c dv``, the exact
    stroke change ``cn - c`` and the part the pressures missed, ``cn - c_pred``."""
    m = R.shape[0]
    n = int(K[K_N])
    c = G[n : n + m]
    o = n + 3 * m + m * n + n
    cn = G[o : o + m]
    o += m + 2 * n + 1 + n
    dc = G[o : o + m]
    cp = G[o + m : o + 2 * m]
    db = G[o + 2 * m : o + 3 * m]
    for k in range(m):
        db[k] = cn[k] - c[k]
        cp[k] = cn[k] - cp[k]  # now the correction
    o = 2 * n
    settle(K, R, W, Z[o : o + 2 * m], Z[o + 2 * m : o + 3 * m], Z[o + 3 * m : o + 4 * m], Z[o + 4 * m : o + 5 * m], dc, db, cp, False)


@numba.njit(cache=True)
def period_end(
    SM: np.ndarray, Z: np.ndarray, c: np.ndarray, jc: np.ndarray, rates: np.ndarray, f: np.ndarray,
    a1: np.ndarray, a2: np.ndarray,
) -> int:  # pragma: no cover - compiled
    """The end of a control period: 1 where ``q`` or ``p`` is not finite; 2 where a linkage
    cannot close at ``q``; else 0 with the stroke rates ``J_c v`` (the inline stroke map; ``jc``
    zero off the entries it knows) in ``rates`` and the piston forces ``a1 p_A - a2 p_B`` (N) in
    ``f``, the same arithmetic as ``Boom.strokes_and_jacobian(q)[1] @ v`` (one joint per
    actuator: the sum is its one product) and the thermal model's forces."""
    m = SM.shape[0]
    n = jc.shape[1]
    o = 2 * n
    for i in range(n):
        if not math.isfinite(Z[i]):
            return 1
    for k in range(2 * m):
        if not math.isfinite(Z[o + k]):
            return 1
    if not strokes_kernel(SM, Z[:n], c, jc, True):
        return 2
    for k in range(m):
        s = 0.0
        for i in range(n):
            s += jc[k, i] * Z[n + i]
        rates[k] = s
        f[k] = a1[k] * Z[o + k] - a2[k] * Z[o + m + k]
    return 0


@numba.njit(cache=True)
def general_post_pre(
    K: np.ndarray, R: np.ndarray, W: np.ndarray, Z: np.ndarray, G: np.ndarray, SM: np.ndarray,
    a: np.ndarray, mass: np.ndarray, contact: int,
) -> bool:  # pragma: no cover - compiled
    """:func:`general_post` of one step (the inline stroke map) then :func:`general_pre` of the
    next, in one call (nothing of Python's runs between them; a ``LinAlgError`` leaves the next
    step's ``general_pre`` undone)."""
    general_post(K, R, W, Z, G, SM, a, mass, contact, True)
    return general_pre(K, R, W, Z, G, SM, True)


@numba.njit(cache=True)
def fast_settle_forces(
    K: np.ndarray, R: np.ndarray, W: np.ndarray, Z: np.ndarray, acc: np.ndarray, scratch: np.ndarray,
    qm: np.ndarray, tau: np.ndarray, arm: np.ndarray,
) -> None:  # pragma: no cover - compiled
    """:func:`fast_settle` of one step then :func:`fast_forces` of the next, in one call."""
    fast_settle(K, R, W, Z, acc, scratch)
    fast_forces(K, R, W, Z, qm, tau, arm)


@numba.njit(cache=True)
def tool_high(t: np.ndarray, r: np.ndarray, probe: np.ndarray) -> bool:  # pragma: no cover - compiled
    """Whether the tool point ``probe[:3]`` (in its joint's frame, placed by ``t``, ``r``) is at
    least ``probe[3]`` high (m): False for NaN."""
    z = t[2] + (r[2, 0] * probe[0] + r[2, 1] * probe[1] + r[2, 2] * probe[2])
    return bool(z >= probe[3])


@numba.njit(cache=True)
def general_free_step(
    K: np.ndarray, R: np.ndarray, W: np.ndarray, Z: np.ndarray, G: np.ndarray, SM: np.ndarray,
    a: np.ndarray, mass: np.ndarray, inline: bool, more: bool, t: np.ndarray, r: np.ndarray, probe: np.ndarray,
) -> int:  # pragma: no cover - compiled
    """A general step's end where the tool is high (:func:`tool_high`): no contact, then
    :func:`general_post` and, with ``more``, the next step's :func:`general_pre` (1, or 0 where
    its linkage cannot close); -1 and nothing done where the tool is not high (Python then takes
    the exact contact test)."""
    if not tool_high(t, r, probe):
        return -1
    general_post(K, R, W, Z, G, SM, a, mass, 0, inline)
    if more:
        return 1 if general_pre(K, R, W, Z, G, SM, True) else 0
    return 1


@numba.njit(cache=True)
def fast_free_step(
    K: np.ndarray, R: np.ndarray, W: np.ndarray, Z: np.ndarray, acc: np.ndarray, scratch: np.ndarray,
    qm: np.ndarray, tau: np.ndarray, arm: np.ndarray, more: bool, t: np.ndarray, r: np.ndarray, probe: np.ndarray,
) -> bool:  # pragma: no cover - compiled
    """A fast step's end where the tool is high (:func:`tool_high`): :func:`fast_settle` and,
    with ``more``, the next step's :func:`fast_forces`; False and nothing done otherwise."""
    if not tool_high(t, r, probe):
        return False
    fast_settle(K, R, W, Z, acc, scratch)
    if more:
        fast_forces(K, R, W, Z, qm, tau, arm)
    return True
