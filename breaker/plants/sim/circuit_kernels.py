"""The hydraulic circuit's per-step arithmetic compiled with numba: the simulator's fast kernels.

The same arithmetic, statement for statement and in the same order, as the Python reference
kernels of :class:`~breaker.plants.sim.circuit.Circuit` (``Circuit.forces``, ``Circuit.settle``),
which stay the documented reference; ``tests/test_sim_kernels.py`` checks that the two agree
on random states (to the last bits: IEEE doubles, no fast-math, the same libm). The Python
kernels read tuples of floats; these read the same constants packed in arrays (laid out by
:func:`pack_rows`) and write the same work arrays (:data:`W_ROWS`, the circuit's state lives
there: its lists are views of these rows).

The integrators' fused steps around them are in :mod:`~breaker.plants.sim.step_kernels`.
Kernels are compiled once and cached on disk (``cache=True``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numba
import numpy as np

from breaker.model import Boom

# scalars K[...]
K_H, K_TH, K_PS, K_PT, K_PR, K_KR, K_QP, K_D0SQ, K_BULK, K_LASH_ON, K_CBV_ON, K_N, K_M = range(13)
N_K = 13

# columns of the per-actuator constants R[k, ...]: the circuit row (18), the stroke-map row (6),
# the backlash half width, the spool matrix (6), the counterbalance valve (7), the valve (12),
# is a cylinder
R_ROW, R_KROW, R_LASH_W, R_SPOOL, R_CBV, R_VALVE, R_CYL, N_R = 0, 18, 24, 25, 31, 38, 50, 51

# rows of the work array W[row, k] (per actuator)
W_ROWS = (
    "g", "dd", "ga", "gb", "da", "db", "vol_a", "vol_b", "jac", "strokes", "lash", "cbv_open", "free",
    "op_a", "op_b", "qs_a", "qs_b", "ss_a", "ss_b", "pump_q", "pump_w",
)
(W_G, W_DD, W_GA, W_GB, W_DA, W_DB, W_VA, W_VB, W_JAC, W_C, W_LASH, W_CBV, W_FREE, W_OPA, W_OPB, W_QSA, W_QSB,
 W_SSA, W_SSB, W_PUMP_Q, W_PUMP_W) = range(len(W_ROWS))  # fmt: skip
# pump_q, pump_w: column 0 only, of the last forces call: the flow the supply edges ask at the
# supply pressure (m^3/s) and its sum of flow times pressure drop (m^3/s Pa) (Circuit.pump)


def joint_stroke_rows(boom: Boom) -> list[tuple[int, bool, float, float, float, float]]:
    """Per actuator (joint index, is a cylinder, gear, k0, k1, offset) of ``c = gear q`` (motors)
    or ``c = sqrt(k0 - k1 cos(q + offset))`` (cylinders spanning exactly their joint).

    The constants are the model's own (``Boom._tri``, ``Boom._mot_gears``, which
    :meth:`Boom.strokes_and_jacobian` uses): one source of the law of cosines. The kernel
    evaluates it inline, as a call per actuator and step would cost several per cent.
    """
    rows: list[tuple[int, bool, float, float, float, float]] = [(0, False, 0.0, 1.0, 0.0, 0.0)] * len(boom.actuators)
    for k, i, off, kk, ab in boom._tri:
        rows[k] = (i, True, 0.0, kk, 2.0 * ab, off)
    for k, i, gear in boom._mot_gears:
        rows[k] = (i, False, gear, 1.0, 0.0, 0.0)
    return rows


def pack_rows(
    rows: Sequence[tuple[float, ...]], krows: Sequence[tuple[int, bool, float, float, float, float]],
    lash_width: Sequence[float], spools: Sequence[tuple[float, ...]],
    cbv_rows: Sequence[tuple[bool, float, float, float, float, float] | None], valves: Sequence[tuple[float, ...]],
    is_cyl: Sequence[bool],
) -> np.ndarray:
    """The circuit's per-actuator constants as one array (columns ``R_*``)."""
    out = np.zeros((len(rows), N_R))
    for k, (r, kr, w, s, cb, v, cyl) in enumerate(
        zip(rows, krows, lash_width, spools, cbv_rows, valves, is_cyl, strict=True)
    ):
        out[k, R_ROW:R_KROW] = r
        out[k, R_KROW:R_LASH_W] = [float(e) for e in kr]
        out[k, R_LASH_W] = w
        out[k, R_SPOOL:R_CBV] = s
        if cb is not None:
            out[k, R_CBV] = 1.0
            out[k, R_CBV + 1:R_VALVE] = [float(e) for e in cb]
        out[k, R_VALVE:R_CYL] = v
        out[k, R_CYL] = 1.0 if cyl else 0.0
    return out


@numba.njit(cache=True)
def forces(
    K: np.ndarray, R: np.ndarray, W: np.ndarray, x: np.ndarray, p: np.ndarray, pos: np.ndarray,
    vel: np.ndarray, c: np.ndarray, tau: np.ndarray, arm: np.ndarray, diagonal: bool,
) -> None:  # pragma: no cover - compiled (tests/test_sim_kernels.py checks it against Circuit.forces)
    """``Circuit.forces`` compiled: one step's actuator forces into ``W`` (and ``tau``, ``arm``).

    Args: as ``Circuit.forces`` (``x`` spools, ``p`` pressures, ``pos``/``vel`` strokes and rates
    at the half step or, with ``diagonal``, joint positions and velocities, ``c`` strokes at the
    step's start), plus the constants ``K``, ``R``, the work array ``W`` and the joint-space
    outputs ``tau`` (N m) and ``arm`` (kg m^2), written with ``diagonal`` only.
    """
    m = p.shape[0] // 2
    h = K[K_H]
    th = K[K_TH]
    thh = th * h
    ps, pt, pr, kr, qp, d0sq, bulk = K[K_PS], K[K_PT], K[K_PR], K[K_KR], K[K_QP], K[K_D0SQ], K[K_BULK]
    ibulk = 1.0 / bulk
    lash_on = K[K_LASH_ON] != 0.0
    cbv_on = K[K_CBV_ON] != 0.0
    total = wdp = 0.0
    for k in range(m):
        V = R[k, R_VALVE:]
        kve, ove, ie, we, hwe, iwe = V[0], V[1], V[2], V[3], V[4], V[5]
        kvr, ovr, ir, wr, hwr, iwr = V[6], V[7], V[8], V[9], V[10], V[11]
        xk = x[k]
        oa = ob = 0.0
        if xk > ove:
            d = xk - ove
            oa = (d * d * iwe if d < we else d - hwe) * ie * kve
        elif -xk > ovr:
            d = -xk - ovr
            ob = (d * d * iwr if d < wr else d - hwr) * ir * kvr
        W[W_OPA, k] = oa
        W[W_OPB, k] = ob
        qa_ = qb_ = sa_ = sb_ = 0.0
        if oa > 0.0:
            d = ps - p[k]
            if d > 0.0:
                r = d * d + d0sq
                r4 = r**-0.25
                qa_ = oa * d * r4
                sa_ = oa * (0.5 * d * d + d0sq) * r4 / r
                wdp += qa_ * d
        if ob > 0.0:
            d = ps - p[m + k]
            if d > 0.0:
                r = d * d + d0sq
                r4 = r**-0.25
                qb_ = ob * d * r4
                sb_ = ob * (0.5 * d * d + d0sq) * r4 / r
                wdp += qb_ * d
        W[W_QSA, k] = qa_
        W[W_QSB, k] = qb_
        W[W_SSA, k] = sa_
        W[W_SSB, k] = sb_
        total += qa_ + qb_
    scale = qp / total if total > qp else 1.0
    W[W_PUMP_Q, 0] = total
    W[W_PUMP_W, 0] = wdp
    for k in range(m):
        a1, a2, va0, sva, vb0, svb, clo, cup = R[k, 0], R[k, 1], R[k, 2], R[k, 3], R[k, 4], R[k, 5], R[k, 6], R[k, 7]
        leak, fc, fs, vs, ve, fv, ks, ds = R[k, 8], R[k, 9], R[k, 10], R[k, 11], R[k, 12], R[k, 13], R[k, 14], R[k, 15]
        hca, hcb = R[k, 16], R[k, 17]
        i = int(R[k, R_KROW])
        cyl = R[k, R_KROW + 1] != 0.0
        gear, k0, k1, off = R[k, R_KROW + 2], R[k, R_KROW + 3], R[k, R_KROW + 4], R[k, R_KROW + 5]
        j = 0.0
        if diagonal:
            if cyl:
                arg = pos[i] + off
                cmk = math.sqrt(k0 - k1 * math.cos(arg))
                j = 0.5 * k1 * math.sin(arg) / cmk
            else:
                cmk = gear * pos[i]
                j = gear
            W[W_JAC, k] = j
            cdk = j * vel[i]
            ck = W[W_C, k]
        else:
            cmk = pos[k]
            cdk = vel[k]
            ck = c[k]
        pa = p[k]
        pb = p[m + k]
        fa = scale * W[W_QSA, k]
        fb = scale * W[W_QSB, k]
        sa = -scale * W[W_SSA, k]
        sb = -scale * W[W_SSB, k]
        oa = W[W_OPA, k]
        ob = W[W_OPB, k]
        if cbv_on and R[k, R_CBV] != 0.0:
            on_a = R[k, R_CBV + 1] != 0.0
            ratio, crack, idp, kc, lag = R[k, R_CBV + 2], R[k, R_CBV + 3], R[k, R_CBV + 4], R[k, R_CBV + 5], R[k, R_CBV + 6]
            y = (((pa + ratio * pb) if on_a else (pb + ratio * pa)) - crack) * idp
            y = W[W_CBV, k] + ((0.0 if y < 0.0 else (1.0 if y > 1.0 else y)) - W[W_CBV, k]) * lag
            W[W_CBV, k] = y
            kcy = kc * y
            if on_a:
                ob = ob * kcy / math.sqrt(ob * ob + kcy * kcy) if ob > 0.0 and kcy > 0.0 else 0.0
            else:
                oa = oa * kcy / math.sqrt(oa * oa + kcy * kcy) if oa > 0.0 and kcy > 0.0 else 0.0
        if oa > 0.0:
            d = pb - pt
            r = d * d + d0sq
            r4 = r**-0.25
            fb -= oa * d * r4
            sb -= oa * (0.5 * d * d + d0sq) * r4 / r
        if ob > 0.0:
            d = pa - pt
            r = d * d + d0sq
            r4 = r**-0.25
            fa -= ob * d * r4
            sa -= ob * (0.5 * d * d + d0sq) * r4 / r
        if pa > pr:
            fa -= kr * (pa - pr)
            sa -= kr
        elif pa < pt:
            fa += kr * (pt - pa)
            sa -= kr
        if pb > pr:
            fb -= kr * (pb - pr)
            sb -= kr
        elif pb < pt:
            fb += kr * (pt - pb)
            sb -= kr
        if leak != 0.0:
            ql = leak * (pa - pb)
            fa -= ql
            fb += ql
            sa -= leak
            sb -= leak
        vola = va0 + sva * ck
        volb = vb0 - svb * ck
        if hca != 0.0 or hcb != 0.0:
            ga = 1.0 / (vola * ibulk + hca)
            gb = 1.0 / (volb * ibulk + hcb)
        else:
            ga = bulk / vola
            gb = bulk / volb
        ga = ga / (1.0 - h * ga * sa)
        gb = gb / (1.0 - h * gb * sb)
        W[W_VA, k] = vola
        W[W_VB, k] = volb
        f = a1 * pa - a2 * pb
        loose = False
        da = db = dd = 0.0
        w = R[k, R_LASH_W]
        if lash_on and w > 0.0:
            e = W[W_LASH, k]
            loose = not ((e >= w and f > 0.0) or (e <= -w and f < 0.0))
            W[W_FREE, k] = 1.0 if loose else 0.0
            if loose:
                ws = (f + h * (a1 * ga * fa - a2 * gb * fb)) / (h * (a1 * a1 * ga + a2 * a2 * gb))
                en = e + h * (ws - cdk)
                en = w if en > w else (-w if en < -w else en)
                W[W_LASH, k] = en
                ws = cdk + (en - e) / h
                da = h * ga * (fa - a1 * ws)
                db = h * gb * (fb + a2 * ws)
                f = 0.0
                dd = 0.0
        if not loose:
            da = h * ga * (fa - a1 * cdk)
            db = h * gb * (fb + a2 * cdk)
            dd = thh * (a1 * a1 * ga + a2 * a2 * gb)
        if fc != 0.0 or fv != 0.0:
            t = math.tanh(cdk / ve)
            lev = fc + (fs - fc) * math.exp(-((cdk / vs) ** 2.0))
            f -= lev * t + fv * cdk
            dd += lev * (1.0 - t * t) / ve + fv
        if cmk > cup:
            f -= ks * (cmk - cup) + ds * cdk
            dd += ds + thh * ks
        elif cmk < clo:
            f += ks * (clo - cmk) - ds * cdk
            dd += ds + thh * ks
        W[W_GA, k] = ga
        W[W_GB, k] = gb
        W[W_DA, k] = da
        W[W_DB, k] = db
        gk = f if loose else f + th * (a1 * da - a2 * db)
        W[W_G, k] = gk
        W[W_DD, k] = dd
        if diagonal:
            tau[i] = j * gk
            arm[i] = thh * j * j * dd


@numba.njit(cache=True)
def settle(
    K: np.ndarray, R: np.ndarray, W: np.ndarray, p: np.ndarray, x: np.ndarray, xd: np.ndarray, u: np.ndarray,
    a: np.ndarray, b: np.ndarray, d: np.ndarray, diagonal: bool,
) -> None:  # pragma: no cover - compiled (tests/test_sim_kernels.py checks it against Circuit.settle)
    """``Circuit.settle`` compiled (its arguments, plus ``K``, ``R`` and ``W``)."""
    m = p.shape[0] // 2
    h = K[K_H]
    th = K[K_TH]
    thh = th * h
    lash_on = K[K_LASH_ON] != 0.0
    for k in range(m):
        a1, a2 = R[k, 0], R[k, 1]
        i = int(R[k, R_KROW])
        cyl = R[k, R_CYL] != 0.0
        gear, k0, k1, off = R[k, R_KROW + 2], R[k, R_KROW + 3], R[k, R_KROW + 4], R[k, R_KROW + 5]
        ga = W[W_GA, k]
        gb = W[W_GB, k]
        if diagonal:
            j = W[W_JAC, k]
            dvi = a[i]
            dcdk = j * dvi
            if cyl:
                cn = math.sqrt(k0 - k1 * math.cos(b[i] + off))
                dck = cn - W[W_C, k]
                e = dck - h * j * (d[i] + th * dvi)
                W[W_C, k] = cn
            else:
                W[W_C, k] = gear * b[i]
                dck = e = 0.0
        else:
            dcdk = a[k]
            dck = b[k]
            e = d[k]
        if lash_on and W[W_FREE, k] != 0.0:
            dcdk = 0.0
        pa = p[k] + W[W_DA, k] - thh * ga * a1 * dcdk
        pb = p[m + k] + W[W_DB, k] + thh * gb * a2 * dcdk
        if cyl:
            pa -= ga * a1 * e
            pb += gb * a2 * e
            va = W[W_VA, k]
            vb = W[W_VB, k]
            xa = a1 * dck / va
            xb = -a2 * dck / vb
            if xa > -0.5:
                pa += ga * va * (xa - math.log1p(xa))
            if xb > -0.5:
                pb += gb * vb * (xb - math.log1p(xb))
        p[k] = pa if pa > 0.0 else 0.0
        p[m + k] = pb if pb > 0.0 else 0.0
        xk, xdk, uk = x[k], xd[k], u[k]
        if xdk == 0.0 and xk == uk:
            continue
        S = R[k, R_SPOOL:R_CBV]
        xn = S[0] * xk + S[1] * xdk + S[4] * uk
        xdn = S[2] * xk + S[3] * xdk + S[5] * uk
        if -1e-12 < xn - uk < 1e-12 and -1e-9 < xdn < 1e-9:
            xn, xdn = uk, 0.0
        xd[k] = xdn
        x[k] = 1.0 if xn > 1.0 else (-1.0 if xn < -1.0 else xn)
