"""The hydraulic circuit of every actuator, written once: the kernel both integrators call.

Per actuator (cylinder, or motor with its shaft as the "stroke"):

* a closed-centre 4/3 valve spool with second-order dynamics, integrated exactly for a held
  set-point, and a positive overlap per direction; per direction a flow gain and a metering
  notch beyond the overlap (:meth:`breaker.model.hydraulics.ValveParams.opening`): mobile
  valve spools carry notches whose area grows progressively before the full slot opens, so
  the flow near the overlap is much smaller than a linear law extrapolated from full opening
  (the thesis' identified overlap lookup table, after Nurmi and Mattila 2017, is such a curve),
* turbulent orifice flow ``K_v x sqrt(dp)`` on each metering edge, smoothed to a linear law
  below ``SimConfig.orifice_smoothing``; load-check valves on the supply edges; the pump's flow
  limit shared by the sections (all supply edges scaled down together),
* port relief and anti-cavitation valves on both chambers (the pump flow at
  ``SimConfig.relief_override`` beyond their setting), internal leakage ``C_L (p_A - p_B)``,
* a counterbalance valve on a cylinder's loaded port
  (:mod:`~breaker.plants.sim.counterbalance`): its opening lags its pressure target and its
  orifice is in series with the meter-out edge (flow into the chamber passes its check),
* chamber pressures ``p_dot = B / V (Q - A c_dot)`` with ``V = V_dead + A x`` (a motor's
  volumes are constant), flows linearised in the chamber's own pressure (backward Euler); with
  hoses (:class:`~breaker.model.hydraulics.HoseParams`) ``p_dot = (Q - A c_dot) / C`` with the
  capacitance ``C = V / B + V_h / B_h`` of oil and hose wall in series (Merritt 1967),
* a motor's gear backlash: inside the play the massless motor shaft turns freely (the
  pressure torque it can hold is nil: its rate is the one that nulls the pressure torque at
  the step's end) and the joint feels no hydraulic torque; on a flank, with the pressure
  torque pressing into it, the shaft drives the joint rigidly as without play,
* the piston force ``p1 A1 - p2 A2`` (:meth:`breaker.model.Actuator.force`), seal friction
  (Coulomb, static with a Stribeck curve, viscous, tanh-smoothed), end stops as stiff
  spring-dampers,
* after the multibody step, the exact oil balance: the stroke change the step assumed is
  corrected to the real one and the linear compression ``-B dV / V`` to ``-B ln(1 + dV / V)``.

``Circuit.forces`` runs before the multibody step (strokes, rates and pressures in; actuator
forces, their implicit slopes and the pressure steps out), ``Circuit.settle`` after it. These
Python kernels are the reference; the integrators run the same arithmetic compiled
(:mod:`~breaker.plants.sim.circuit_kernels`, on :attr:`Circuit.K`, :attr:`Circuit.R` and the
work array :attr:`Circuit.W`, whose rows the circuit's state attributes are views of).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
from scipy.linalg import expm

from breaker.model import Boom, Cylinder
from breaker.model.hydraulics import Hydraulics
from breaker.plants.sim import circuit_kernels as kern
from breaker.plants.sim.config import SimConfig
from breaker.plants.sim.counterbalance import read_counterbalance

THETA = 0.5
"""Implicit weight of the linearised coupling, stops and contacts (the implicit midpoint rule)."""


class Circuit:
    """The hydraulic circuits of a boom's actuators: constants and per-step kernel.

    Args:
        boom: The boom (areas and stroke limits).
        hydraulics: Its hydraulic parameters.
        config: Simulator settings (switches, smoothing, stops).
        diagonal: ``J_c`` is diagonal (every cylinder spans exactly its joint, motors drive
            theirs through a gear): the kernels then take joint positions and velocities,
            evaluate the strokes themselves (the model's law of cosines, inlined) and map
            their results to joint space (:attr:`tau`, :attr:`armature`). Otherwise they take
            strokes and stroke rates from the caller (the general path).

    Attributes:
        forces: The kernel before the multibody solve (actuator forces, their slopes, the
            pressure steps).
        settle: The kernel after it (pressures after the velocity change, exact oil balance,
            spools).
        g: Actuator forces of the last ``forces`` call with the implicit pressure step at
            constant velocity (N; N m of shaft): ``p1 A1 - p2 A2`` minus friction and end-stop
            forces, plus ``theta`` times the force change of the step's pressure change.
        dd: Linearised stiffness-times-step plus damping of each actuator
            (``theta h B A^2 / V`` + friction slope + stops) (N s/m).
        tau: With ``diagonal``: joint torques ``J_c^T g`` (N m).
        armature: With ``diagonal``: the implicit term ``theta h J_c^T D J_c`` (kg m^2).
        strokes: With ``diagonal``: the strokes at the current joint positions (m; rad), kept
            by ``settle`` (set them when the state is set).
    """

    def __init__(self, boom: Boom, hydraulics: Hydraulics, config: SimConfig, diagonal: bool = False):
        cfg, hyd = config, hydraulics
        self.h = h = cfg.physics_step
        self.m = m = len(boom.actuators)
        self.ps = float(min(hyd.supply_pressure, hyd.relief_pressure))
        self.pt = float(hyd.tank_pressure)
        self.pr = float(hyd.relief_pressure)
        self.qp = float(hyd.pump_flow)
        self.kr = float(hyd.pump_flow / cfg.relief_override)
        self.d0sq = float(cfg.orifice_smoothing**2)
        self.bulk = float(hyd.bulk_modulus)
        on = 1.0 if cfg.friction else 0.0
        self.rows: list[tuple[float, ...]] = []
        self.valves: list[tuple[float, ...]] = []
        self.spools: list[tuple[float, float, float, float, float, float]] = []
        self.is_cyl: list[bool] = []
        self.lash_width: list[float] = []
        for act, ah in zip(boom.actuators, hyd.actuators, strict=True):
            cyl = isinstance(act, Cylinder)
            self.is_cyl.append(cyl)
            a1, a2 = float(act.area_1), float(act.area_2)
            ch, fr, va = ah.chambers, ah.friction, ah.valve
            dead_a, dead_b = float(ch.dead_volume_a), float(ch.dead_volume_b)
            hose = ah.hose if cfg.hoses else None
            ca = cb = 0.0
            if hose is not None:
                dead_a += float(hose.volume_a)
                dead_b += float(hose.volume_b)
                ca, cb = float(hose.compliance_a), float(hose.compliance_b)
            gear = 1.0 if cyl else float(getattr(act, "gear_ratio", 1.0))
            self.lash_width.append(0.5 * gear * float(ah.backlash) if cfg.backlash else 0.0)
            self.rows.append((
                a1, a2,
                dead_a - a1 * act.lower if cyl else dead_a, a1 if cyl else 0.0,
                dead_b + a2 * act.upper if cyl else dead_b, a2 if cyl else 0.0,
                float(act.lower), float(act.upper), float(ch.leakage) if cfg.leakage else 0.0,
                on * fr.coulomb, on * fr.static, float(fr.stribeck_velocity),
                float(fr.smoothing_velocity), on * fr.viscous,
                float(cfg.end_stop_stiffness if cyl else cfg.motor_stop_stiffness),
                float(cfg.end_stop_damping if cyl else cfg.motor_stop_damping),
                ca, cb,
            ))
            kv = float(va.flow_coefficient)
            ove, ovr = float(va.overlap_extend), float(va.overlap_retract)
            shaped = cfg.valve_shape
            we, wr = (float(va.notch_extend), float(va.notch_retract)) if shaped else (0.0, 0.0)
            ge, gr = (float(va.flow_gain_extend), float(va.flow_gain_retract)) if shaped else (1.0, 1.0)
            self.valves.append((
                kv * ge, ove, 1.0 / (1.0 - ove - 0.5 * we), we, 0.5 * we, 0.5 / we if we > 0.0 else 0.0,
                kv * gr, ovr, 1.0 / (1.0 - ovr - 0.5 * wr), wr, 0.5 * wr, 0.5 / wr if wr > 0.0 else 0.0,
            ))
            w, z = va.bandwidth, va.damping
            aug = np.zeros((3, 3))
            aug[0, 1] = 1.0
            aug[1, 0] = -w * w
            aug[1, 2] = w * w
            aug[1, 1] = -2.0 * z * w
            e = expm(aug * h)
            self.spools.append(
                (float(e[0, 0]), float(e[0, 1]), float(e[1, 0]), float(e[1, 1]), float(e[0, 2]), float(e[1, 2]))
            )
        # counterbalance valves (plants/sim/counterbalance.py): per actuator (on port A, R, p_crack,
        # 1 / dp_open, K_c, 1 - exp(-h / tau)) or None; their openings are state
        self.cbv_rows: list[tuple[bool, float, float, float, float, float] | None] = [
            None if cb is None else (
                cb.port == "a", cb.pilot_ratio, cb.crack_pressure, 1.0 / cb.open_pressure_rise,
                cb.flow_coefficient, -math.expm1(-h / cb.time_constant),
            )
            for cb in (read_counterbalance(boom) if cfg.counterbalance else [None] * m)
        ]
        self._krows = kern.joint_stroke_rows(boom) if diagonal else [(0, False, 0.0, 1.0, 0.0, 0.0)] * m
        self.K = np.zeros(kern.N_K)
        """The compiled kernels' scalars (``circuit_kernels.K_*``)."""
        self.K[[kern.K_H, kern.K_TH, kern.K_PS, kern.K_PT, kern.K_PR, kern.K_KR, kern.K_QP, kern.K_D0SQ, kern.K_BULK]] = (
            h, THETA, self.ps, self.pt, self.pr, self.kr, self.qp, self.d0sq, self.bulk
        )
        self.K[[kern.K_LASH_ON, kern.K_CBV_ON, kern.K_N, kern.K_M]] = (
            any(w > 0.0 for w in self.lash_width), any(r is not None for r in self.cbv_rows), boom.nq, m
        )
        self.R = kern.pack_rows(self.rows, self._krows, self.lash_width, self.spools, self.cbv_rows, self.valves, self.is_cyl)
        """The compiled kernels' per-actuator constants (columns ``circuit_kernels.R_*``)."""
        self.W = np.zeros((len(kern.W_ROWS), m))
        """The kernels' work array: per actuator the outputs, the state and the scratch (rows
        ``circuit_kernels.W_ROWS``); the attributes below are views of its rows."""
        (self.g, self.dd, self._ga, self._gb, self._da, self._db, self._vol_a, self._vol_b, self._jac,
         self.strokes, self.lash, self.cbv_open, self.free) = self.W[: kern.W_FREE + 1]  # fmt: skip
        # lash: per motor with backlash, shaft angle over the gear minus the joint's (shaft rad);
        # cbv_open: per actuator, its counterbalance valve's opening in [0, 1] (0 without one);
        # free: per actuator, 1 while the motor shaft is inside its gear play (no joint torque)
        self.pump = self.W[kern.W_PUMP_Q : kern.W_PUMP_W + 1, 0]
        """Of the last ``forces`` call: the flow the supply edges ask at the supply pressure
        (m^3/s) and its sum of flow times pressure drop (m^3/s Pa) (plants/sim/thermal.py); a
        view of column 0 of the work rows ``pump_q``, ``pump_w``."""
        self.tau = np.zeros(boom.nq)
        self.armature = np.zeros(boom.nq)
        self.forces = self._forces_kernel(diagonal)
        self.settle = self._settle_kernel(diagonal)

    def volumes(self, c: list[float]) -> tuple[list[float], list[float]]:
        """Chamber volumes (V_A, V_B) (m^3) at strokes ``c`` (m; rad for motors)."""
        va = [r[2] + r[3] * ck for r, ck in zip(self.rows, c, strict=True)]
        vb = [r[4] - r[5] * ck for r, ck in zip(self.rows, c, strict=True)]
        return va, vb

    def capacitances(self, c: list[float]) -> tuple[list[float], list[float]]:
        """Chamber capacitances ``dV/dp`` (C_A, C_B) (m^3/Pa) at strokes ``c``: oil plus hose wall."""
        va, vb = self.volumes(c)
        ca = [v / self.bulk + r[16] for v, r in zip(va, self.rows, strict=True)]
        cb = [v / self.bulk + r[17] for v, r in zip(vb, self.rows, strict=True)]
        return ca, cb

    # The reference kernels are closures over the constants and the work rows (the compiled ones
    # in circuit_kernels.py are what the integrators call; tests/test_sim_kernels.py compares them).
    def _forces_kernel(self, diagonal: bool) -> Callable[[list[float], list[float], list[float], list[float], list[float]], None]:
        m = self.m
        h = self.h
        th = THETA
        thh = th * h
        ps, pt, pr, kr, qp, d0sq, bulk = self.ps, self.pt, self.pr, self.kr, self.qp, self.d0sq, self.bulk
        rows, vrows = self.rows, self.valves
        g_, dd_, tau, armature = self.g, self.dd, self.tau, self.armature
        ga_, gb_, da_, db_, vol_a, vol_b = self._ga, self._gb, self._da, self._db, self._vol_a, self._vol_b
        op_a, op_b = [0.0] * m, [0.0] * m
        qs_a, qs_b, ss_a, ss_b = [0.0] * m, [0.0] * m, [0.0] * m, [0.0] * m
        tanh, exp = math.tanh, math.exp
        cs, jac = self.strokes, self._jac
        sqrt, cos, sin = math.sqrt, math.cos, math.sin
        span = range(m)
        krows = self._krows
        rows_k: list[tuple[Any, ...]] = [(*r, *kr) for r, kr in zip(rows, krows, strict=True)]  # one unpack per actuator
        ibulk = 1.0 / bulk
        lash, lash_w, free = self.lash, self.lash_width, self.free
        lash_on = any(w > 0.0 for w in lash_w)
        cbv_rows, cbv = self.cbv_rows, self.cbv_open
        cbv_on = any(r is not None for r in cbv_rows)
        pump = self.pump

        def forces(x: list[float], p: list[float], pos: list[float], vel: list[float], c: list[float]) -> None:
            """One step's actuator forces into ``g`` and ``dd`` (and ``tau``, ``armature``).

            Args:
                x: Spool positions (fractions of travel).
                p: Chamber pressures (Pa), all A chambers then all B chambers.
                pos: Strokes at the half step (m; rad), for the end stops; with ``diagonal``
                    the joint positions there (rad).
                vel: Stroke rates at the half step (m/s; rad/s); with ``diagonal`` the joint
                    velocities (rad/s).
                c: Strokes at the step's start (m; rad), for the chamber volumes; with
                    ``diagonal`` unused (:attr:`strokes`).
            """
            # supply edges first: the pump's flow limit is shared by all sections
            total = wdp = 0.0
            for k in span:
                kve, ove, ie, we, hwe, iwe, kvr, ovr, ir, wr, hwr, iwr = vrows[k]
                xk = x[k]
                oa = ob = 0.0
                if xk > ove:  # past the overlap: the notch's quadratic area, then the slot's linear one
                    d = xk - ove
                    oa = (d * d * iwe if d < we else d - hwe) * ie * kve
                elif -xk > ovr:
                    d = -xk - ovr
                    ob = (d * d * iwr if d < wr else d - hwr) * ir * kvr
                op_a[k] = oa
                op_b[k] = ob
                qa_ = qb_ = sa_ = sb_ = 0.0
                if oa > 0.0:
                    d = ps - p[k]
                    if d > 0.0:  # the load-check valve blocks reverse flow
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
                qs_a[k], qs_b[k], ss_a[k], ss_b[k] = qa_, qb_, sa_, sb_
                total += qa_ + qb_
            scale = qp / total if total > qp else 1.0
            pump[0] = total
            pump[1] = wdp
            for k in span:
                a1, a2, va0, sva, vb0, svb, clo, cup, leak, fc, fs, vs, ve, fv, ks, ds, hca, hcb, i, cyl, gear, k0, k1, off = rows_k[k]
                if diagonal:
                    if cyl:  # the law of cosines, Boom.strokes_and_jacobian inlined
                        arg = pos[i] + off
                        cmk = sqrt(k0 - k1 * cos(arg))
                        j = 0.5 * k1 * sin(arg) / cmk
                    else:
                        cmk = gear * pos[i]
                        j = gear
                    jac[k] = j
                    cdk = j * vel[i]
                    ck = cs[k]
                else:
                    cmk = pos[k]
                    cdk = vel[k]
                    ck = c[k]
                pa = p[k]
                pb = p[m + k]
                fa = scale * qs_a[k]
                fb = scale * qs_b[k]
                sa = -scale * ss_a[k]
                sb = -scale * ss_b[k]
                oa = op_a[k]
                ob = op_b[k]
                if cbv_on and (cb := cbv_rows[k]) is not None:  # the loaded port's outflow through its valve
                    on_a, ratio, crack, idp, kc, lag = cb
                    y = (((pa + ratio * pb) if on_a else (pb + ratio * pa)) - crack) * idp
                    y = cbv[k] + ((0.0 if y < 0.0 else (1.0 if y > 1.0 else y)) - cbv[k]) * lag
                    cbv[k] = y
                    kcy = kc * y
                    if on_a:
                        ob = ob * kcy / sqrt(ob * ob + kcy * kcy) if ob > 0.0 and kcy > 0.0 else 0.0
                    else:
                        oa = oa * kcy / sqrt(oa * oa + kcy * kcy) if oa > 0.0 and kcy > 0.0 else 0.0
                if oa > 0.0:  # B -> T
                    d = pb - pt
                    r = d * d + d0sq
                    r4 = r**-0.25
                    fb -= oa * d * r4
                    sb -= oa * (0.5 * d * d + d0sq) * r4 / r
                if ob > 0.0:  # A -> T
                    d = pa - pt
                    r = d * d + d0sq
                    r4 = r**-0.25
                    fa -= ob * d * r4
                    sa -= ob * (0.5 * d * d + d0sq) * r4 / r
                if pa > pr:  # port relief
                    fa -= kr * (pa - pr)
                    sa -= kr
                elif pa < pt:  # anti-cavitation
                    fa += kr * (pt - pa)
                    sa -= kr
                if pb > pr:
                    fb -= kr * (pb - pr)
                    sb -= kr
                elif pb < pt:
                    fb += kr * (pt - pb)
                    sb -= kr
                if leak:
                    ql = leak * (pa - pb)
                    fa -= ql
                    fb += ql
                    sa -= leak
                    sb -= leak
                # chambers: gamma' = gamma / (1 - h gamma S), the pressure step without the velocity change
                vola = va0 + sva * ck
                volb = vb0 - svb * ck
                if hca or hcb:  # hoses: oil and wall capacitances in series
                    ga = 1.0 / (vola * ibulk + hca)
                    gb = 1.0 / (volb * ibulk + hcb)
                else:
                    ga = bulk / vola
                    gb = bulk / volb
                ga = ga / (1.0 - h * ga * sa)
                gb = gb / (1.0 - h * gb * sb)
                vol_a[k] = vola
                vol_b[k] = volb
                f = a1 * pa - a2 * pb  # the piston force, Actuator.force inlined
                loose = False
                if lash_on and lash_w[k] > 0.0:  # gear play: on a flank pressed into, or free
                    w = lash_w[k]
                    e = lash[k]
                    loose = not ((e >= w and f > 0.0) or (e <= -w and f < 0.0))
                    free[k] = loose
                    if loose:
                        # the massless shaft's rate that nulls the pressure torque at the step's end
                        ws = (f + h * (a1 * ga * fa - a2 * gb * fb)) / (h * (a1 * a1 * ga + a2 * a2 * gb))
                        en = e + h * (ws - cdk)
                        en = w if en > w else (-w if en < -w else en)
                        lash[k] = en
                        ws = cdk + (en - e) / h
                        da = h * ga * (fa - a1 * ws)
                        db = h * gb * (fb + a2 * ws)
                        f = 0.0
                        dd = 0.0
                if not loose:
                    da = h * ga * (fa - a1 * cdk)
                    db = h * gb * (fb + a2 * cdk)
                    dd = thh * (a1 * a1 * ga + a2 * a2 * gb)
                if fc or fv:  # seal friction, smooth Stribeck
                    t = tanh(cdk / ve)
                    lev = fc + (fs - fc) * exp(-((cdk / vs) ** 2))
                    f -= lev * t + fv * cdk
                    dd += lev * (1.0 - t * t) / ve + fv
                if cmk > cup:  # end stops
                    f -= ks * (cmk - cup) + ds * cdk
                    dd += ds + thh * ks
                elif cmk < clo:
                    f += ks * (clo - cmk) - ds * cdk
                    dd += ds + thh * ks
                ga_[k] = ga
                gb_[k] = gb
                da_[k] = da
                db_[k] = db
                gk = f if loose else f + th * (a1 * da - a2 * db)
                g_[k] = gk
                dd_[k] = dd
                if diagonal:
                    tau[i] = j * gk
                    armature[i] = thh * j * j * dd

        return forces

    def _settle_kernel(
        self, diagonal: bool
    ) -> Callable[[list[float], list[float], list[float], list[float], list[float], list[float], list[float]], None]:
        m = self.m
        h = self.h
        th = THETA
        thh = th * h
        cs, jac = self.strokes, self._jac
        sqrt, cos = math.sqrt, math.cos
        log1p = math.log1p
        krows = self._krows
        prows: list[tuple[Any, ...]] = [(r[0], r[1], cyl, *kr) for r, cyl, kr in zip(self.rows, self.is_cyl, krows, strict=True)]
        srows = self.spools
        ga_, gb_, da_, db_, vol_a, vol_b = self._ga, self._gb, self._da, self._db, self._vol_a, self._vol_b
        span = range(m)
        free = self.free
        lash_on = any(w > 0.0 for w in self.lash_width)

        def settle(
            p: list[float], x: list[float], xd: list[float], u: list[float],
            a: list[float], b: list[float], d: list[float],
        ) -> None:
            """Finish the step in place: pressures after the velocity change, exact oil balance, spools.

            Args:
                p: Chamber pressures (Pa), updated.
                x: Spool positions, updated.
                xd: Spool velocities (1/s), updated.
                u: Spool set-points.
                a: The step's stroke-rate change (m/s; rad/s); with ``diagonal`` the joint
                    velocity change (rad/s).
                b: The exact stroke change over the step (m; rad); with ``diagonal`` the new
                    joint positions (rad).
                d: The exact stroke change minus the one the pressures saw (m; rad); with
                    ``diagonal`` the joint velocities at the step's start (rad/s).
            """
            for k in span:
                a1, a2, cyl, i, _, gear, k0, k1, off = prows[k]
                ga = ga_[k]
                gb = gb_[k]
                if diagonal:
                    j = jac[k]
                    dvi = a[i]
                    dcdk = j * dvi
                    if cyl:
                        # strokes at the new q; the change the pressures saw was h J_c v_mid
                        c = sqrt(k0 - k1 * cos(b[i] + off))
                        dck = c - cs[k]
                        e = dck - h * j * (d[i] + th * dvi)
                        cs[k] = c
                    else:
                        cs[k] = gear * b[i]
                        dck = e = 0.0
                else:
                    dcdk = a[k]
                    dck = b[k]
                    e = d[k]
                if lash_on and free[k]:
                    dcdk = 0.0  # the shaft in its play does not see the joint's velocity change
                pa = p[k] + da_[k] - thh * ga * a1 * dcdk
                pb = p[m + k] + db_[k] + thh * gb * a2 * dcdk
                if cyl:
                    # the stroke the pressures saw is corrected to the exact one (closed chambers
                    # conserve oil) ...
                    pa -= ga * a1 * e
                    pb += gb * a2 * e
                    # ... and the linear compression -B dV / V to the exact -B ln(1 + dV / V)
                    va = vol_a[k]
                    vb = vol_b[k]
                    xa = a1 * dck / va
                    xb = -a2 * dck / vb
                    # (a step that changes a chamber by half its volume or more is outside what
                    # the step can resolve anyway: the linear compression stands there, instead
                    # of a logarithm that diverges as the volume goes to zero)
                    if xa > -0.5:
                        pa += ga * va * (xa - log1p(xa))
                    if xb > -0.5:
                        pb += gb * vb * (xb - log1p(xb))
                p[k] = pa if pa > 0.0 else 0.0  # gauge pressure floors where a chamber cavitates
                p[m + k] = pb if pb > 0.0 else 0.0
                # spool: exact second-order response to the held set-point
                xk, xdk, uk = x[k], xd[k], u[k]
                if xdk == 0.0 and xk == uk:
                    continue  # at rest on its set-point
                p11, p12, p21, p22, g1, g2 = srows[k]
                xn = p11 * xk + p12 * xdk + g1 * uk
                xdn = p21 * xk + p22 * xdk + g2 * uk
                if -1e-12 < xn - uk < 1e-12 and -1e-9 < xdn < 1e-9:
                    xn, xdn = uk, 0.0  # settled: snap to rest
                xd[k] = xdn
                x[k] = 1.0 if xn > 1.0 else (-1.0 if xn < -1.0 else xn)

        return settle

